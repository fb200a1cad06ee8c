"""Compile every kernel before the first real file arrives.

numba compiles a kernel the first time it is called and caches the machine code on disk
(:mod:`kinematics.jit`): about 6 s for all of them after an install, a fraction of a second
to load them from the cache afterwards. :func:`compile_kernels` pays that once, up front, by
running a short synthetic session through every reader, the whole processing and every
writer. The web workers call it when they start, before their processes fork, and the
container image calls it when it is built.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

from kinematics import pipeline
from kinematics.io.mot import read_mot
from kinematics.io.trc import read_trc
from kinematics.simulate import simulate_session, write_session

__all__ = ["compile_kernels"]


def compile_kernels() -> float:
    """Run a half-second synthetic session through reading, processing and writing.

    Returns
    -------
    float
        Seconds it took (compilation or loading from the cache included).
    """
    start = time.perf_counter()
    sim = simulate_session(seed=0, duration_s=0.5)
    with tempfile.TemporaryDirectory() as tmp:
        paths = write_session(sim, tmp)
        ref1, ref2, task = (pipeline.read(paths[role]) for role in ("ref1", "ref2", "task"))
        result = pipeline.process_session(ref1, ref2, [task], pipeline.ProcessOptions())
        written = pipeline.write_outputs(result, Path(tmp) / "out")
        for path in written:
            if path.suffix == ".trc":
                read_trc(path)
            elif path.suffix == ".mot":
                read_mot(path)
    return time.perf_counter() - start
