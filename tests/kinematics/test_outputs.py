"""The QC of each task and the session report are plain JSON where they are built."""

from __future__ import annotations

import json

from kinematics import pipeline, simulate


def _plain(value) -> bool:
    if isinstance(value, dict):
        return all(type(k) is str and _plain(v) for k, v in value.items())
    if isinstance(value, list):
        return all(_plain(v) for v in value)
    return type(value) in (str, int, float, bool, type(None))


def test_the_qc_and_the_report_hold_only_plain_json_values(tmp_path):
    paths = simulate.write_session(simulate.simulate_session(seed=3, duration_s=0.5), tmp_path)
    result = pipeline.process_session(
        pipeline.read(paths["ref1"]),
        pipeline.read(paths["ref2"]),
        [pipeline.read(paths["task"])],
        pipeline.ProcessOptions(),
    )
    for qc in [task.qc for task in result.tasks] + [result.report]:
        assert _plain(qc)
        assert json.loads(json.dumps(qc, allow_nan=False)) == qc
    written = {p.name: p for p in pipeline.write_outputs(result, tmp_path / "out")}
    assert json.loads(written["report.json"].read_text()) == result.report
