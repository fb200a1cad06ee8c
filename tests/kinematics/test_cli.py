"""The command line as other programs call it: exact forms, outputs, exit statuses."""

import hashlib
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from kinematics import angles
from kinematics.io.mot import read_mot
from kinematics.io.osim_model import PLACEMENT_COORDINATES


def run(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "kinematics", *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        check=False,
    )


def process(ref1: Path, ref2: Path, task: Path, out: Path, *extra: str):
    return run(
        "process",
        "--ref1",
        str(ref1),
        "--ref2",
        str(ref2),
        "--task",
        str(task),
        "--out",
        str(out),
        *extra,
    )


@pytest.fixture(scope="module")
def simulated(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("sim")
    done = run("simulate", "--out", str(out), "--seed", "3")
    assert done.returncode == 0, done.stderr
    return out


def test_simulate_writes_a_session_with_its_true_angles(simulated):
    names = {p.name for p in simulated.iterdir()}
    assert {"ref1.csv", "ref2.csv", "grasp.csv", "grasp_true_angles.csv"} <= names


def test_process_writes_mot_angles_trc_and_report_that_match_the_truth(simulated, tmp_path):
    out = tmp_path / "out"
    done = process(simulated / "ref1.csv", simulated / "ref2.csv", simulated / "grasp.csv", out)
    assert done.returncode == 0, done.stderr
    assert {
        "grasp.mot",
        "grasp_angles.csv",
        "grasp.trc",
        "grasp_ik_setup.xml",
        "report.json",
    } <= {p.name for p in out.iterdir()}
    columns, values = read_mot(out / "grasp.mot")
    assert list(columns) == [
        "time",
        *PLACEMENT_COORDINATES,
        *angles.MOT_ARM_COLUMNS,
        *angles.MOT_HAND_COLUMNS,
    ]
    truth = np.genfromtxt(simulated / "grasp_true_angles.csv", delimiter=",", names=True)
    for name in ("mcp2_flexion", "pip4_flexion", "cmc1_abduction", "mcp5_abduction"):
        got = values[:, list(columns).index(name)]
        # The files hold a fixed number of decimals: compare at the written precision.
        np.testing.assert_allclose(got, truth[name], atol=0.01)
    report = json.loads((out / "report.json").read_text())
    assert report["input_checksums"] == {
        name: hashlib.sha256((simulated / name).read_bytes()).hexdigest()
        for name in ("ref1.csv", "ref2.csv", "grasp.csv")
    }
    assert report["parameters"]["max_gap"] == 10
    assert report["tasks"][0]["wrist_source"] == "vicon"


def test_process_with_a_missing_required_marker_exits_2_with_one_line_naming_it(
    simulated, tmp_path
):
    lines = (simulated / "ref1.csv").read_text().splitlines()
    names_row = next(i for i, line in enumerate(lines) if ":CMC2" in line)
    lines[names_row] = lines[names_row].replace(":CMC2", ":XYZ2")
    broken = tmp_path / "ref1.csv"
    broken.write_text("\n".join(lines) + "\n")
    done = process(broken, simulated / "ref2.csv", simulated / "grasp.csv", tmp_path / "o")
    assert done.returncode == 2
    assert len(done.stderr.strip().splitlines()) == 1
    assert "ref1.csv" in done.stderr and "CMC2" in done.stderr
    assert "Traceback" not in done.stderr


@pytest.mark.parametrize("content", [b"", b"\x00\x01\x02garbage\xff", b"hello,world\n1,2\n"])
def test_unreadable_files_exit_2_naming_the_file(simulated, tmp_path, content):
    bad = tmp_path / "task.csv"
    bad.write_bytes(content)
    done = process(simulated / "ref1.csv", simulated / "ref2.csv", bad, tmp_path / "o")
    assert done.returncode == 2
    assert "task.csv" in done.stderr and "Traceback" not in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1


def test_a_missing_file_exits_2(tmp_path):
    done = run("inspect", str(tmp_path / "nope.csv"))
    assert done.returncode == 2 and "nope.csv" in done.stderr


def test_inspect_prints_the_promised_json_keys(simulated):
    done = run("inspect", str(simulated / "grasp.csv"))
    assert done.returncode == 0, done.stderr
    info = json.loads(done.stdout)
    assert {
        "format",
        "rate_hz",
        "first_frame",
        "n_frames",
        "units",
        "subjects",
        "markers",
        "model_outputs",
    } <= set(info)
    assert info["rate_hz"] == 100 and info["units"] == "mm"
    marker = info["markers"][0]
    assert {"name", "subject", "missing_frames", "longest_gap"} <= set(marker)
    assert {m["name"] for m in info["model_outputs"]} >= {
        "RShoulderAngles",
        "RElbowAngles",
        "RWristAngles",
    }


def test_process_on_a_left_hand_without_cmc34_interpolates_and_succeeds(tmp_path):
    sim = tmp_path / "sim"
    assert run("simulate", "--out", str(sim), "--hand", "left", "--omit-cmc34").returncode == 0
    done = process(
        sim / "ref1.csv", sim / "ref2.csv", sim / "grasp.csv", tmp_path / "out", "--cmc34", "auto"
    )
    assert done.returncode == 0, done.stderr
    report = json.loads((tmp_path / "out" / "report.json").read_text())
    assert report["side"] == "left" and report["cmc34"] == "interpolate"


def test_an_arm_mapping_file_chooses_the_model_output_components(simulated, tmp_path):
    mapping = tmp_path / "arm.json"
    mapping.write_text(json.dumps({"elbow_flexion": ["WristAngles", "Z"]}))
    out = tmp_path / "out"
    done = process(
        simulated / "ref1.csv",
        simulated / "ref2.csv",
        simulated / "grasp.csv",
        out,
        "--arm-mapping",
        str(mapping),
    )
    assert done.returncode == 0, done.stderr
    columns, values = read_mot(out / "grasp.mot")
    col = list(columns)
    np.testing.assert_allclose(
        values[:, col.index("elbow_flexion")], values[:, col.index("wrist_deviation")]
    )
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"knee": ["KneeAngles", "X"]}))
    done = process(
        simulated / "ref1.csv",
        simulated / "ref2.csv",
        simulated / "grasp.csv",
        out,
        "--arm-mapping",
        str(bad),
    )
    assert done.returncode == 2 and "knee" in done.stderr


def test_a_simulated_session_without_axial_rotation_passes_validate_opensim(tmp_path):
    sim, out = tmp_path / "sim", tmp_path / "out"
    assert run("simulate", "--out", str(sim), "--no-axial", "--seed", "5").returncode == 0
    done = process(sim / "ref1.csv", sim / "ref2.csv", sim / "grasp.csv", out)
    assert done.returncode == 0, done.stderr
    done = run("validate-opensim", str(out))
    assert done.returncode == 0, done.stdout + done.stderr
    assert "grasp" in done.stdout and "RMS 0.00" in done.stdout


def test_process_says_on_stderr_when_a_session_fails_the_quality_checks(simulated, tmp_path):
    done = process(
        simulated / "ref2.csv", simulated / "ref1.csv", simulated / "grasp.csv", tmp_path
    )
    assert done.returncode == 0, done.stderr  # the files are still written
    lines = done.stderr.splitlines()
    assert lines[0] == "quality: fail"
    assert "looks like the thumb posture" in lines[1] and "were they swapped?" in lines[1]
    report = json.loads((tmp_path / "report.json").read_text())
    assert report["quality"]["verdict"] == "fail"


def test_process_is_silent_on_stderr_for_a_good_session(simulated, tmp_path):
    done = process(
        simulated / "ref1.csv", simulated / "ref2.csv", simulated / "grasp.csv", tmp_path
    )
    assert done.returncode == 0 and done.stderr == ""


#: Runs the command line in this process, then prints which heavy packages it imported.
LOADED = """
import sys
from kinematics import cli
try:
    cli.main(sys.argv[1:])
except SystemExit:
    pass
heavy = {"numba", "llvmlite", "scipy", "pandas", "opensim"}
print("loaded:", *sorted(heavy & {m.split(".")[0] for m in sys.modules}))
"""


@pytest.mark.parametrize(
    "argv", [["--help"], ["process", "--help"], ["validate-opensim", "--help"], ["simulate", "-h"]]
)
def test_the_help_of_every_command_imports_no_compiler_scipy_or_opensim(argv):
    # Start-up time: a command loads the numerical libraries only when it computes.
    done = subprocess.run(
        [sys.executable, "-c", LOADED, *argv], capture_output=True, text=True, check=True
    )
    assert "usage:" in done.stdout
    assert done.stdout.strip().splitlines()[-1] == "loaded:"


def test_the_import_check_sees_a_command_that_computes(simulated):
    """Guards the test above: reading a capture does load the kernels' compiler."""
    argv = ["inspect", str(simulated / "grasp.csv")]
    done = subprocess.run(
        [sys.executable, "-c", LOADED, *argv], capture_output=True, text=True, check=True
    )
    assert "numba" in done.stdout.strip().splitlines()[-1].split()


def test_process_imports_no_scipy_module_it_does_not_use(simulated, tmp_path):
    # numba imports scipy's top level (a version check) but, the kernels being loaded from
    # the cache without its compiler (kinematics.jit), not scipy.linalg for its BLAS probe;
    # the placement needs no scipy.spatial, and gap filling and the filter load theirs only
    # when they run.
    argv = ["process", "--ref1", str(simulated / "ref1.csv"), "--ref2", str(simulated / "ref2.csv")]
    argv += ["--task", str(simulated / "grasp.csv"), "--out", str(tmp_path / "out")]
    shown = 'sorted({m.split(".")[1] for m in sys.modules if m.startswith("scipy.")})'
    script = LOADED + f'print("scipy:", *{shown})\n'
    done = subprocess.run(
        [sys.executable, "-c", script, *argv], capture_output=True, text=True, check=True
    )
    lines = done.stdout.splitlines()
    scipy = set(lines[-1].split()[1:])
    assert "_lib" in scipy  # the check sees what is imported
    assert not scipy & {"linalg", "spatial", "interpolate", "signal", "ndimage", "optimize"}
    assert "pandas" not in lines[-2].split()
