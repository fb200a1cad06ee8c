"""Hand and upper-limb kinematics from optical motion capture.

The UJI-Hand model (25 anatomical hand angles from homogeneous transformation matrices,
reference-compensated, ZXY Euler angles) joined to the 7 arm angles of the Vicon Upper Limb
model. numpy and scipy, ezc3d for C3D files, and numba for the few loops over frames and
bytes that array operations cannot make fast enough (:mod:`kinematics.jit`); no web
framework.

Conventions, once for the whole package: arrays are time-first, float64. Points are
``(n_frames, 3)`` in millimetres, transforms ``(n_frames, 4, 4)``, angles ``(n_frames,)`` in
degrees at the edges (radians inside the numerics). NaN marks a missing sample; it flows
through every computation and is reported, it is never an error. Bad input raises
:class:`kinematics.errors.KinematicsInputError` with a message that names the file, the line
or the marker, what was expected and what was found.
"""

from kinematics.errors import KinematicsInputError

__version__ = "0.1.0"

__all__ = ["KinematicsInputError", "__version__"]
