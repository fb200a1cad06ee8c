import subprocess
import sys


def test_warming_up_compiles_every_kernel_of_the_library(tmp_path):
    # A new process with an empty kernel cache, so nothing is compiled before the warm-up.
    script = """
import importlib, pkgutil, numba
from numba.core.registry import CPUDispatcher
import kinematics
modules = [importlib.import_module(m.name)
           for m in pkgutil.walk_packages(kinematics.__path__, "kinematics.")
           if not m.name.endswith("__main__")]
kernels = {f"{m.__name__}.{k}": v for m in modules for k, v in vars(m).items()
           if isinstance(v, CPUDispatcher) and v.__module__ == m.__name__}
assert len(kernels) >= 10, sorted(kernels)
from kinematics.warmup import compile_kernels
compile_kernels()
print(sorted(k for k, v in kernels.items() if not v.signatures))
"""
    env = {"NUMBA_CACHE_DIR": str(tmp_path), "PATH": ""}
    done = subprocess.run(
        [sys.executable, "-c", script], env=env, capture_output=True, text=True, check=True
    )
    assert done.stdout.strip() == "[]", done.stdout
