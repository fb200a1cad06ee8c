"""The command line: ``python -m kinematics process|inspect|simulate|bids-import|validate-opensim``.

Bad input ends with exit status 2 and one line on stderr naming the file, the line or the
marker and what was expected; never a traceback.
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import json
import sys
from collections.abc import Callable, Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path
from typing import TYPE_CHECKING, Any

from kinematics.errors import KinematicsInputError
from kinematics.options import OPTIONS, Option, ProcessOptions, problems
from kinematics.validate_limits import MAX_IK_RMS_DEG, MAX_RMS_MM

if TYPE_CHECKING:
    from kinematics.capture import Capture

EXIT_BAD_INPUT = 2


def _read_and_hash(path: Path) -> tuple[bytes | None, str | None]:
    """The file's bytes and their SHA-256; ``(None, None)`` when it cannot be read (the
    reader then says why, as for any unreadable file)."""
    try:
        data = path.read_bytes()
    except OSError:
        return None, None
    return data, hashlib.sha256(data).hexdigest()


def _parse(
    read_capture: Callable[..., Capture], path: Path, read: Future[tuple[bytes | None, str | None]]
) -> tuple[Capture, str | None]:
    data, checksum = read.result()
    return read_capture(path, data=data), checksum


def _read_inputs(paths: Sequence[Path]) -> tuple[list[Capture], dict[str, str]]:
    """The captures of ``paths`` and the SHA-256 of each file, by file name.

    The files are read, hashed and parsed on one thread while the library and its compiled
    kernels are loaded on this one: reading, hashlib and the parser's kernels release the
    GIL. The reads start before any of the library is imported; the parsing once the
    readers are (imported here, so that the reading thread imports nothing while this one
    imports the processing modules: the two would otherwise wait on each other's
    half-imported modules).
    """
    with ThreadPoolExecutor(max_workers=1) as reading:
        read = [reading.submit(_read_and_hash, p) for p in paths]
        from kinematics.io import read_capture

        parsed = [
            reading.submit(_parse, read_capture, p, r) for p, r in zip(paths, read, strict=True)
        ]
        from kinematics import pipeline  # noqa: F401  (loaded while the files are parsed)
        from kinematics.jit import prepare_dispatch

        prepare_dispatch()  # also while the files are parsed

        # Each file's bytes are dropped once parsed (the parse's future holds only its
        # capture and checksum).
        del read
        captures: list[Capture] = []
        checksums: dict[str, str] = {}
        try:
            for path, done in zip(paths, parsed, strict=True):
                capture, checksum = done.result()
                captures.append(capture)
                if checksum is not None:
                    checksums[path.name] = checksum
        except BaseException:
            # A bad file is reported now, not after the files behind it are parsed.
            reading.shutdown(cancel_futures=True)
            raise
    return captures, checksums


def _existing(path: str) -> Path:
    p = Path(path)
    if not p.is_file():
        raise KinematicsInputError(f"{path}: no such file; expected a Vicon CSV, C3D or TRC file")
    return p


def _cmd_process(args: argparse.Namespace) -> int:
    from kinematics.arm import ArmMapping

    options = dataclasses.replace(
        ProcessOptions.from_values({o.name: getattr(args, o.name) for o in OPTIONS}),
        arm_mapping=ArmMapping.load(args.arm_mapping).columns if args.arm_mapping else None,
    )
    found = problems(options)
    if found:
        raise KinematicsInputError(" ".join(found))
    paths = [_existing(args.ref1), _existing(args.ref2), *(_existing(t) for t in args.task)]
    captures, checksums = _read_inputs(paths)
    from kinematics import pipeline

    result = pipeline.process_session(
        captures[0], captures[1], captures[2:], options, input_checksums=checksums
    )
    for path in pipeline.write_outputs(result, args.out):
        print(path)
    # The files are written whatever the checks say; a person reading the terminal should
    # still learn that the session looks wrong (report.json says how).
    quality = result.report["quality"]
    if quality["verdict"] != "pass":  # type: ignore[index]
        print(f"quality: {quality['verdict']}", file=sys.stderr)  # type: ignore[index]
        for reason in quality["reasons"]:  # type: ignore[index]
            print(f"  {reason}", file=sys.stderr)
    return 0


def _cmd_inspect(args: argparse.Namespace) -> int:
    from kinematics.io.inspect import inspect_file

    print(json.dumps(inspect_file(_existing(args.file)), indent=2))
    return 0


def _cmd_simulate(args: argparse.Namespace) -> int:
    from kinematics.simulate import simulate_session, write_session

    sim = simulate_session(
        seed=args.seed,
        hand=args.hand,
        omit_cmc34=args.omit_cmc34,
        noise_mm=args.noise,
        duration_s=args.duration,
        axial=not args.no_axial,
    )
    for path in write_session(sim, args.out).values():
        print(path)
    return 0


def _cmd_bids_import(args: argparse.Namespace) -> int:
    from kinematics.bids.captures import import_tree

    for path in import_tree(args.root, args.out):
        print(path)
    return 0


def _cmd_validate_opensim(args: argparse.Namespace) -> int:
    from kinematics.validate_opensim import validate

    return validate(
        Path(args.dir), max_rms_mm=args.max_rms_mm, ik=args.ik, max_ik_rms_deg=args.max_ik_rms_deg
    )


#: How each kind of processing option is read from the command line (kinematics.options).
_CLI_KINDS: dict[str, dict[str, Any]] = {
    "choice": {"type": str},
    "frames": {"type": int, "metavar": "N"},
    "hertz": {"type": float, "metavar": "HZ"},
    "name": {"type": str, "metavar": "PROFILE"},
}


def _add_option(parser: argparse.ArgumentParser, option: Option) -> None:
    """One processing option as a flag; its value is checked by options.problems, so a bad
    value reads as on the web form."""
    kind = dict(_CLI_KINDS[option.kind])
    if option.choices:
        kind["metavar"] = "{" + ",".join(option.values) + "}"
    parser.add_argument(
        option.flag,
        dest=option.name,
        default=option.default,
        help=option.help,
        **kind,
    )


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m kinematics",
        description="Hand and upper-limb angles (UJI-Hand + Vicon Upper Limb) from motion capture.",
    )
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("process", help="compute the angles of a session's tasks")
    p.add_argument("--ref1", required=True, help="static capture of the fingers' reference")
    p.add_argument("--ref2", required=True, help="static capture of the thumb's reference")
    p.add_argument("--task", required=True, action="append", help="task capture (repeatable)")
    p.add_argument("--out", required=True, help="output folder")
    for option in OPTIONS:
        _add_option(p, option)
    p.add_argument(
        "--arm-mapping",
        default=None,
        metavar="JSON",
        help='arm columns from other model outputs: {"elbow_flexion": ["ElbowAngles", "X"], ...}',
    )
    p.set_defaults(func=_cmd_process)

    p = sub.add_parser("inspect", help="print what a capture file holds, as JSON")
    p.add_argument("file")
    p.set_defaults(func=_cmd_inspect)

    p = sub.add_parser("simulate", help="write a synthetic session with its true angles")
    p.add_argument("--out", required=True)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--hand", choices=("right", "left"), default="right")
    p.add_argument("--omit-cmc34", action="store_true", help="leave out CMC3 and CMC4")
    p.add_argument("--noise", type=float, default=0.0, metavar="MM", help="marker noise SD")
    p.add_argument("--duration", type=float, default=3.0, metavar="S", help="task length")
    p.add_argument(
        "--no-axial",
        action="store_true",
        help="no axial rotation at any joint (what the OpenSim model can play exactly)",
    )
    p.set_defaults(func=_cmd_simulate)

    p = sub.add_parser(
        "bids-import",
        help="read a Motion-BIDS tree written by this library back into TRC and angle files",
    )
    p.add_argument("root", metavar="ROOT", help="the BIDS tree's root folder")
    p.add_argument("out", metavar="OUT", help="an empty folder for the captures")
    p.set_defaults(func=_cmd_bids_import)

    p = sub.add_parser(
        "validate-opensim",
        help="play every .mot of an output folder or a bundle (folder or .zip) with OpenSim",
    )
    p.add_argument("dir", metavar="PATH", help="output folder, bundle folder or bundle .zip")
    p.add_argument(
        "--max-rms-mm",
        type=float,
        default=MAX_RMS_MM,
        help="largest lab RMS of a task between model and measured markers, mm",
    )
    p.add_argument(
        "--ik",
        action="store_true",
        help="also run OpenSim's inverse kinematics with each task's setup file and compare",
    )
    p.add_argument(
        "--max-ik-rms-deg",
        type=float,
        default=MAX_IK_RMS_DEG,
        help="largest RMS difference of a coordinate between OpenSim's IK and the .mot, deg",
    )
    p.set_defaults(func=_cmd_validate_opensim)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args))
    except KinematicsInputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except OSError as exc:  # unreadable input or unwritable output folder
        where = exc.filename or "input"
        print(f"error: {where}: {exc.strerror or exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
