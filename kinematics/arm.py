"""The seven arm angles, taken from the Vicon Upper Limb model outputs.

The method is in docs/method.md, section "Arm angles".

Vicon computes shoulder angles in a YZY sequence and elbow and wrist angles in XZY; its
model outputs hold them as three-component channels (``RShoulderAngles`` X, Y, Z, ...). The
mapping from output components to ``.mot`` columns is configurable per lab, because
Plug-in Gait exports and lab-specific models order their components differently.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from kinematics.angles import MOT_ARM_COLUMNS
from kinematics.capture import Capture
from kinematics.errors import KinematicsInputError

_COMPONENTS = {"X": 0, "Y": 1, "Z": 2}

#: Default mapping: column -> (output name without the side letter, component).
DEFAULT_MAPPING: dict[str, tuple[str, str]] = {
    "shoulder_plane": ("ShoulderAngles", "X"),
    "shoulder_elevation": ("ShoulderAngles", "Y"),
    "shoulder_rotation": ("ShoulderAngles", "Z"),
    "elbow_flexion": ("ElbowAngles", "X"),
    "pro_sup": ("ElbowAngles", "Y"),
    "wrist_flexion": ("WristAngles", "X"),
    "wrist_deviation": ("WristAngles", "Z"),
}


@dataclass(frozen=True)
class ArmMapping:
    """Which model output component feeds each arm column (the side letter is added)."""

    columns: dict[str, tuple[str, str]] = field(default_factory=lambda: dict(DEFAULT_MAPPING))

    @classmethod
    def from_dict(cls, data: Mapping[str, object], *, source: str = "arm mapping") -> ArmMapping:
        """Read ``{"shoulder_plane": ["ShoulderAngles", "X"], ...}``; unknown keys refused."""
        columns = dict(DEFAULT_MAPPING)
        for key, value in data.items():
            if key not in MOT_ARM_COLUMNS:
                raise KinematicsInputError(
                    f"{source}: unknown arm column {key!r}; expected one of "
                    f"{', '.join(MOT_ARM_COLUMNS)}"
                )
            if (
                not isinstance(value, list | tuple)
                or len(value) != 2
                or str(value[1]).upper() not in _COMPONENTS
            ):
                raise KinematicsInputError(
                    f"{source}: {key} must be [output name, component X|Y|Z], found {value!r}"
                )
            columns[key] = (str(value[0]), str(value[1]).upper())
        return cls(columns)

    @classmethod
    def load(cls, path: str | Path) -> ArmMapping:
        try:
            data = json.loads(Path(path).read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            raise KinematicsInputError(
                f"{Path(path).name}: cannot read the arm mapping ({exc}); expected a JSON object"
            ) from exc
        if not isinstance(data, dict):
            raise KinematicsInputError(f"{Path(path).name}: expected a JSON object")
        return cls.from_dict(data, source=Path(path).name)


def arm_angles(
    capture: Capture, *, side: str, subject: str = "", mapping: ArmMapping | None = None
) -> dict[str, np.ndarray]:
    """Arm columns of a task, aligned to its frames.

    Parameters
    ----------
    capture : Capture
        The task capture; its model outputs are already aligned to its frames.
    side : {"right", "left"}
        Selects ``R...`` or ``L...`` outputs.
    subject : str
        Prefer outputs of this subject when the file has several.

    Returns
    -------
    dict of str to ndarray, shape (n_frames,)
        Degrees, every column of :data:`kinematics.angles.MOT_ARM_COLUMNS`, or an empty dict
        when the capture has none of the outputs. A capture with some but not all of them is
        refused, naming the missing output.
    """
    mapping = mapping or ArmMapping()
    letter = "R" if side == "right" else "L"
    outputs: dict[str, np.ndarray] = {}
    for ch in capture.model_outputs:
        if subject and ch.subject and ch.subject != subject:
            continue
        outputs.setdefault(ch.name.upper(), ch.values)
    wanted = {col: (letter + name).upper() for col, (name, _) in mapping.columns.items()}
    present = [col for col, name in wanted.items() if name in outputs]
    if not present:
        return {}
    missing = sorted({wanted[c] for c in wanted if c not in present})
    if missing:
        raise KinematicsInputError(
            f"{capture.source}: model output {missing[0]} is missing (expected the Upper Limb "
            f"outputs {', '.join(sorted(set(wanted.values())))} or none of them)"
        )
    result: dict[str, np.ndarray] = {}
    for col, (_, comp) in mapping.columns.items():
        values = outputs[wanted[col]]
        k = _COMPONENTS[comp]
        if values.shape[1] <= k:
            raise KinematicsInputError(
                f"{capture.source}: model output {wanted[col]} has {values.shape[1]} "
                f"components; expected at least {k + 1} for component {comp}"
            )
        result[col] = np.array(values[:, k], dtype=float)
    return result
