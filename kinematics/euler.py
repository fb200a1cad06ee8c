"""Rotation matrices and the ZXY Euler decomposition of the UJI-Hand model.

Production does not call this module's decomposition: the angles of every capture come
from the compiled kernel :func:`kinematics.hand._zxy_arguments`, which composes each joint's
rotation and writes the arguments of the same ``asin`` and ``atan2`` as below. Here is the
readable statement of it, and the reference the kernel is held to:
``test_the_kernel_gives_the_numpy_composition_and_decomposition`` in
``tests/kinematics/test_hand_kernel.py`` requires the kernel's angles to equal those of
:func:`decompose_zxy` within 1e-9 degrees, and ``tests/kinematics/test_euler.py`` holds
:func:`decompose_zxy` to scipy's ``Rotation.as_euler("ZXY")``.

Convention (paper eq. 13; docs/method.md, "The ZXY decomposition"): a joint's
reference-compensated rotation is written ``R = Rz(gamma) @ Rx(alpha) @ Ry(beta)`` —
intrinsic rotations about the proximal frame's Z (flexion/extension), then the once-rotated
X (abduction/adduction), then the twice-rotated Y (axial rotation about the distal segment's
long axis). Inverting that product gives

    alpha = asin(R[2, 1]),  beta = atan2(-R[2, 0], R[2, 2]),  gamma = atan2(-R[0, 1], R[1, 1]).

The sequence is singular when ``cos(alpha) = 0`` (alpha = ±90°): Z and Y then coincide. The
decomposition flags those frames, sets beta to 0 there, and gives the whole Z–Y rotation to
gamma. Matrices are ``(..., 3, 3)`` arrays whose columns are the rotated frame's axes.
"""

from __future__ import annotations

import numpy as np

#: |cos(alpha)| under which the ZXY sequence is treated as singular.
GIMBAL_TOLERANCE = 1e-6


def rot_x(angle: np.ndarray | float) -> np.ndarray:
    """Rotation about X by ``angle`` radians, shape ``(..., 3, 3)``."""
    return _axis_rotation(angle, 0)


def rot_y(angle: np.ndarray | float) -> np.ndarray:
    """Rotation about Y by ``angle`` radians, shape ``(..., 3, 3)``."""
    return _axis_rotation(angle, 1)


def rot_z(angle: np.ndarray | float) -> np.ndarray:
    """Rotation about Z by ``angle`` radians, shape ``(..., 3, 3)``."""
    return _axis_rotation(angle, 2)


def _axis_rotation(angle: np.ndarray | float, axis: int) -> np.ndarray:
    a = np.asarray(angle, dtype=float)
    c, s = np.cos(a), np.sin(a)
    out = np.zeros(a.shape + (3, 3))
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    out[..., axis, axis] = 1.0
    out[..., i, i] = c
    out[..., j, j] = c
    out[..., i, j] = -s
    out[..., j, i] = s
    return out


def compose_zxy(
    gamma: np.ndarray | float, alpha: np.ndarray | float, beta: np.ndarray | float
) -> np.ndarray:
    """``Rz(gamma) @ Rx(alpha) @ Ry(beta)`` (radians), shape ``(..., 3, 3)``."""
    return rot_z(gamma) @ rot_x(alpha) @ rot_y(beta)


def decompose_zxy(rotation: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """ZXY angles of rotation matrices.

    Parameters
    ----------
    rotation : ndarray, shape (..., 3, 3)

    Returns
    -------
    gamma, alpha, beta : ndarray, shape (...)
        Radians: about Z (F/E), about X (Ab/Ad), about Y (axial). NaN where the input is NaN.
    singular : ndarray of bool, shape (...)
        True where ``|cos(alpha)| < GIMBAL_TOLERANCE``; beta is 0 there.
    """
    r = np.asarray(rotation, dtype=float)
    return _decompose(
        r[..., 0, 0],
        r[..., 1, 0],
        r[..., 0, 1],
        r[..., 1, 1],
        r[..., 2, 0],
        r[..., 2, 1],
        r[..., 2, 2],
    )


def _decompose(
    r00: np.ndarray,
    r10: np.ndarray,
    r01: np.ndarray,
    r11: np.ndarray,
    r20: np.ndarray,
    r21: np.ndarray,
    r22: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The decomposition from the five (seven at the singularity) entries it needs."""
    alpha = np.arcsin(np.clip(r21, -1.0, 1.0))
    beta = np.arctan2(-r20, r22)
    gamma = np.arctan2(-r01, r11)
    # cos(alpha) from the entries themselves (asin loses precision near ±90°), squared.
    singular = r20 * r20 + r22 * r22 < GIMBAL_TOLERANCE**2
    if np.any(singular):
        beta = np.where(singular, 0.0, beta)
        gamma = np.where(singular, np.arctan2(r10, r00), gamma)
    return gamma, alpha, beta, singular
