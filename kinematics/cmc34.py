"""CMC3 and CMC4: measured, or interpolated on the line from CMC2 to CMC5.

Some labs leave out the markers on the third and fourth carpometacarpal joints. The UJI-Hand
model then puts them on the segment CMC2-CMC5, at one and two thirds of its length, frame by
frame. Within a session the choice is made once (:func:`resolve_cmc34`) and applied to every
capture (:func:`apply_cmc34`), so that Ref1, Ref2 and the tasks agree.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from kinematics.errors import KinematicsInputError
from kinematics.gaps import has_complete_sample
from kinematics.markers import OPTIONAL
from kinematics.options import CMC34

CMC34_MODES: tuple[str, ...] = CMC34.values  # "auto", "measured", "interpolate"


def _has_data(points: Mapping[str, np.ndarray], name: str) -> bool:
    """True when the marker exists and has at least one complete sample."""
    if name not in points:
        return False
    values = np.asarray(points[name], dtype=np.float64)
    return values.ndim == 2 and values.shape[1] == 3 and bool(has_complete_sample(values))


def _check_cmc34_mode(mode: str) -> None:
    if mode not in CMC34_MODES:
        raise KinematicsInputError(
            f"cmc34 option: expected one of {', '.join(CMC34_MODES)}; found {mode!r}"
        )


def resolve_cmc34(mode: str, captures_points: Sequence[Mapping[str, np.ndarray]]) -> str:
    """Decide once for a whole session whether CMC3/CMC4 are measured or interpolated.

    ``"auto"`` gives ``"interpolate"`` when any capture (Ref1, Ref2 or a task) lacks CMC3 or
    CMC4, or has it missing in every frame; otherwise ``"measured"``.

    Returns
    -------
    str
        ``"measured"`` or ``"interpolate"``, to pass to :func:`apply_cmc34` for every capture.
    """
    _check_cmc34_mode(mode)
    if mode != "auto":
        return mode
    complete = all(_has_data(p, "CMC3") and _has_data(p, "CMC4") for p in captures_points)
    return "measured" if complete else "interpolate"


def apply_cmc34(
    points: Mapping[str, np.ndarray], mode: str, *, source: str
) -> tuple[dict[str, np.ndarray], dict[str, str]]:
    """Measured or interpolated CMC3/CMC4.

    Interpolation puts them on the CMC2-CMC5 segment, frame by frame:
    ``CMC3 = CMC2 + (CMC5 - CMC2)/3``, ``CMC4 = CMC2 + 2 (CMC5 - CMC2)/3``; NaN where CMC2 or
    CMC5 is missing. Both are replaced together, never one alone.

    Parameters
    ----------
    points : dict of str to ndarray, shape (n_frames, 3)
        Canonical markers, mm. Not modified.
    mode : {"auto", "measured", "interpolate"}
        ``"auto"`` interpolates when CMC3 or CMC4 is absent or missing in every frame.
        Within a session, decide with :func:`resolve_cmc34` and pass its result.
    source : str
        File name, for messages.

    Returns
    -------
    points : dict of str to ndarray, shape (n_frames, 3)
        A new dict of new arrays.
    provenance : dict of str to str
        ``{"CMC3": "measured" | "interpolated", "CMC4": ...}``.
    """
    _check_cmc34_mode(mode)
    out = {k: np.array(v, dtype=np.float64, copy=True) for k, v in points.items()}
    has = {n: _has_data(points, n) for n in OPTIONAL}
    if mode == "measured" or (mode == "auto" and all(has.values())):
        if not all(has.values()):
            state = ", ".join(f"{n} {'present' if has[n] else 'absent'}" for n in OPTIONAL)
            raise KinematicsInputError(
                f"{source}: CMC3 and CMC4 must be measured (cmc34 = measured); found {state}"
            )
        return out, {n: "measured" for n in OPTIONAL}
    for base in ("CMC2", "CMC5"):
        if base not in points:
            raise KinematicsInputError(
                f"{source}: cannot interpolate CMC3/CMC4: marker {base} is missing "
                "(expected CMC2 and CMC5)"
            )
    cmc2 = out["CMC2"]
    step = (out["CMC5"] - cmc2) / 3.0
    out["CMC3"] = cmc2 + step
    out["CMC4"] = cmc2 + 2.0 * step
    return out, {n: "interpolated" for n in OPTIONAL}
