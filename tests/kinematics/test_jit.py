import subprocess
import sys


def test_without_a_writable_cache_folder_the_kernels_compile_in_memory_with_a_warning():
    # numba finds no cache location (as for a read-only install run by a user without a
    # home): the library must still import and compute, and say why it is slow.
    script = """
import warnings
import numba.core.caching
numba.core.caching.CacheImpl._locator_classes = []
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    from kinematics import pipeline
    from kinematics.simulate import simulate_session
sim = simulate_session(seed=1, duration_s=0.5)
result = pipeline.process_session(sim.ref1, sim.ref2, [sim.task], pipeline.ProcessOptions())
error = abs(result.tasks[0].angles.column("pip3_flexion") - sim.true_angles["pip3_flexion"])
print(len([w for w in caught if "NUMBA_CACHE_DIR" in str(w.message)]), float(error.max()))
"""
    done = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, check=True
    )
    warnings_seen, error = done.stdout.split()
    assert warnings_seen == "1"
    assert float(error) < 1e-6
