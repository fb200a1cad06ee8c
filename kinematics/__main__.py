"""Entry point of ``python -m kinematics``."""

import gc
import sys

# A command runs for a few seconds and exits. Python's cyclic collector would spend a tenth
# of its CPU time walking, again and again, the hundreds of thousands of long-lived objects
# the start-up makes (numba's type registries, the library's modules) to free next to nothing:
# the data are numpy arrays, freed by reference counting. Only this entry point turns it off;
# the library and the web workers keep Python's default.
gc.disable()

from kinematics.cli import main  # noqa: E402

code = main()
# The interpreter's finalization still runs one collection whatever gc.disable() says, which
# walks those same objects (0.1-0.2 s after a process run). Frozen, they are skipped; they
# hold no file or other resource (the command has closed its files), and reference counting
# still frees everything that is not in a cycle.
gc.freeze()
sys.exit(code)
