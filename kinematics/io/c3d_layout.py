"""The structure of a C3D file, checked against the file's length before a reader sees it.

A C3D file is a sequence of 512-byte blocks: a header block, a parameter section, then the
data. The header gives the block where the parameters start (byte 1, counted from 1), the
number of points, analog samples per frame, first and last frame, the scale (negative for
floating-point data) and the block where the data start. The parameter section opens with
four bytes, the fourth of which names the processor that wrote the file: 84 Intel, 85 DEC,
86 MIPS (SGI). It says how every number in the file is stored: little-endian integers for
Intel and DEC, big-endian for MIPS; IEEE floats for Intel and MIPS, VAX floats for DEC.

Then come groups and parameters, each a record: name length, group id (negative for a
group), the name, a 16-bit offset to the next record counted from the offset itself (0 on
the last), and for a parameter its element size (-1 text, 1 byte, 2 int16, 4 float), its
dimensions and its values. Readers size their buffers from these numbers, so a damaged or
hostile file can make them allocate gigabytes or read past the end of the file. Every size
is therefore checked here against the bytes the file really holds, in time proportional to
the parameter section alone (at most 255 blocks).
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass, field

from kinematics.errors import KinematicsInputError
from kinematics.io._common import PathLike, source_name

__all__ = ["C3DLayout", "read_layout", "PROCESSORS"]

BLOCK = 512
#: Processor-type byte of the parameter section: the machine that wrote the file.
PROCESSORS = {84: "Intel", 85: "DEC", 86: "MIPS (SGI)"}
_TYPES = (-1, 1, 2, 4)
_ADVICE = "re-export the trial as C3D from the capture software"
_Value = str | list[str] | float | list[float]


@dataclass(frozen=True)
class C3DLayout:
    """What a C3D file declares about itself, with every size checked against its length.

    Attributes
    ----------
    processor : str
        ``"Intel"``, ``"DEC"`` or ``"MIPS (SGI)"``.
    n_points, analog_per_frame : int
        Header words 2 and 3.
    first_frame, last_frame : int
        Header words 4 and 5, counted from 1 as the header stores them.
    float_data : bool
        The data are 32-bit floats (negative scale), else 16-bit integers.
    data_start_block : int
        Block (counted from 1) where the data section starts.
    header_rate : float
        Header words 11-12, the frame rate (``POINT:RATE`` says it again).
    file_bytes : int
        Length of the file.
    parameters : dict
        ``{"GROUP": {"NAME": value}}``: text as a string (or a list of strings for 2-D
        text), numbers as a float or a list of floats.
    types : dict
        ``{"GROUP:NAME": element size}``, -1 text, 1 byte, 2 int16, 4 float, as stored.
    """

    processor: str
    n_points: int
    analog_per_frame: int
    first_frame: int
    last_frame: int
    float_data: bool
    data_start_block: int
    header_rate: float
    file_bytes: int
    parameters: dict[str, dict[str, _Value]] = field(default_factory=dict)
    types: dict[str, int] = field(default_factory=dict)

    @property
    def n_frames(self) -> int:
        return max(self.last_frame - self.first_frame + 1, 0)

    def text(self, group: str, name: str) -> str:
        """A text parameter as one stripped string (``""`` when absent)."""
        value = self.parameters.get(group, {}).get(name)
        if isinstance(value, list):
            return " ".join(str(v) for v in value).strip()
        return value.strip() if isinstance(value, str) else ""


class _Numbers:
    """Decodes the integers and floats of one processor type."""

    def __init__(self, processor: int):
        self.order = ">" if processor == 86 else "<"
        self.dec = processor == 85

    def int16(self, raw: bytes, at: int) -> int:
        return int(struct.unpack_from(self.order + "h", raw, at)[0])

    def uint16(self, raw: bytes, at: int) -> int:
        return int(struct.unpack_from(self.order + "H", raw, at)[0])

    def float32s(self, raw: bytes, count: int) -> list[float]:
        return (
            [self.float32(raw, 4 * i) for i in range(count)]
            if self.dec
            else [float(v) for v in struct.unpack(f"{self.order}{count}f", raw)]
        )

    def float32(self, raw: bytes, at: int) -> float:
        if self.dec:
            # VAX F-float: the two 16-bit halves swapped relative to IEEE, an exponent bias
            # of 128 and a hidden bit worth one half, so the IEEE reading is 4 times too big.
            b = raw[at : at + 4]
            return float(struct.unpack("<f", bytes((b[2], b[3], b[0], b[1])))[0]) / 4.0
        return float(struct.unpack_from(self.order + "f", raw, at)[0])


def _refuse(source: str, what: str) -> KinematicsInputError:
    return KinematicsInputError(f"{source}: not a readable C3D file: {what}; {_ADVICE}")


def read_layout(path: PathLike, *, name: str | None = None) -> C3DLayout:
    """Read and check the header and parameter section of a C3D file.

    Parameters
    ----------
    path : str or path-like
        The file.
    name : str, optional
        File name to use in messages instead of the path's.

    Returns
    -------
    C3DLayout

    Raises
    ------
    KinematicsInputError
        Not a C3D file, an unknown processor type, a parameter or data section that runs
        past the end of the file, or parameter records that do not chain.
    """
    source = source_name(path, name)
    try:
        with open(path, "rb") as f:
            head = f.read(BLOCK)
            f.seek(0, 2)
            size = f.tell()
            if len(head) < BLOCK or head[1] != 0x50:
                raise KinematicsInputError(f"{source}: expected a C3D file, found other data")
            start = (head[0] - 1) * BLOCK
            if head[0] < 2 or start + 4 > size:
                raise _refuse(
                    source,
                    f"the header puts the parameters at block {head[0]}, but the file holds "
                    f"{size // BLOCK} blocks",
                )
            f.seek(start)
            section = f.read(255 * BLOCK)  # the parameter section holds at most 255 blocks
    except OSError as exc:
        raise KinematicsInputError(f"{source}: cannot read the file ({exc.strerror})") from None
    processor = section[3]
    if processor not in PROCESSORS:
        raise _refuse(
            source,
            f"the processor type is {processor}, expected 84 (Intel), 85 (DEC) or 86 (MIPS)",
        )
    nums = _Numbers(processor)
    # Records are read up to the end of the section the file declares (its block count, or
    # up to the data when they follow the parameters): a record whose offset points past it
    # ends the section, as some writers got the last offset wrong (AMASS on SGI machines
    # wrote one little-endian offset in big-endian files).
    data_block = nums.uint16(head, 16)
    blocks = max(section[2], data_block - head[0] if data_block > head[0] else 0, 1)
    if start + blocks * BLOCK > size:
        raise _refuse(
            source,
            f"the file ends inside its parameter section ({size - start:,} of "
            f"{blocks * BLOCK:,} bytes): it was cut short",
        )
    parameters, types = _parameters(section[: blocks * BLOCK], nums, source)
    layout = C3DLayout(
        processor=PROCESSORS[processor],
        n_points=nums.uint16(head, 2),
        analog_per_frame=nums.uint16(head, 4),
        first_frame=nums.uint16(head, 6),
        last_frame=nums.uint16(head, 8),
        float_data=nums.float32(head, 12) < 0,
        data_start_block=data_block,
        header_rate=nums.float32(head, 20),
        file_bytes=size,
        parameters=parameters,
        types=types,
    )
    _check_data(layout, source)
    _check_analog(layout, source)
    return layout


def _check_analog(layout: C3DLayout, source: str) -> None:
    """Readers index ``ANALOG:SCALE`` and ``OFFSET`` by channel: each must cover them all."""
    analog = layout.parameters.get("ANALOG", {})
    used = analog.get("USED")
    channels = int(used[0] if isinstance(used, list) and used else used or 0)  # type: ignore[arg-type]
    if channels <= 0 or layout.analog_per_frame == 0:
        return
    for key in ("SCALE", "OFFSET"):
        value = analog.get(key)
        count = len(value) if isinstance(value, list) else 1
        if value is None or count == 0:  # ezc3d crashes on these; fewer values it pads
            raise _refuse(source, f"ANALOG:{key} gives no values for {channels} analog channels")


def _check_data(layout: C3DLayout, source: str) -> None:
    if layout.data_start_block < 1:
        raise _refuse(source, f"the header puts the data at block {layout.data_start_block}")
    per_frame = (4 * layout.n_points + layout.analog_per_frame) * (4 if layout.float_data else 2)
    need = (layout.data_start_block - 1) * BLOCK + layout.n_frames * per_frame
    if need > layout.file_bytes:
        held = max(layout.file_bytes - (layout.data_start_block - 1) * BLOCK, 0)
        frames = held // per_frame if per_frame else 0
        raise _refuse(
            source,
            f"the header declares {layout.n_frames} frames of {layout.n_points} points and "
            f"{layout.analog_per_frame} analog samples ({need:,} bytes), but the file "
            f"holds {layout.file_bytes:,} bytes (about {frames} frames): it was cut short or "
            "its header is damaged",
        )


def _parameters(
    section: bytes, nums: _Numbers, source: str
) -> tuple[dict[str, dict[str, _Value]], dict[str, int]]:
    """``{group: {name: value}}`` and ``{"GROUP:NAME": element size}`` from the parameter
    records, each checked to fit."""
    groups: dict[int, str] = {}
    values: list[tuple[int, str, _Value, int]] = []
    end = len(section)
    pos = 4
    while pos + 2 <= end:
        length = abs(struct.unpack_from("b", section, pos)[0])
        group_id = struct.unpack_from("b", section, pos + 1)[0]
        if length == 0 or group_id == 0:
            break
        body = pos + 2 + length + 2
        if body > end:
            raise _refuse(source, f"the parameter record at byte {pos} runs past its section")
        name = section[pos + 2 : pos + 2 + length].decode("latin-1").strip().upper()
        label = "".join(c if c.isprintable() else "?" for c in name)  # messages stay one line
        offset = nums.int16(section, body - 2)
        following = body - 2 + offset if offset > 0 else end
        if following > end:  # a wrong last offset: this record is the last one
            following, offset = end, 0
        if group_id < 0:
            groups[-group_id] = label
        else:
            value = _value(section, body, following, nums, label, source)
            values.append((group_id, label, value, struct.unpack_from("b", section, body)[0]))
        if offset <= 0:  # 0 ends the section; a negative offset would loop
            break
        pos = following
    out: dict[str, dict[str, _Value]] = {name: {} for name in groups.values()}
    types: dict[str, int] = {}
    for group_id, label, value, kind in values:
        group = groups.get(group_id, f"GROUP{group_id}")
        out.setdefault(group, {})[label] = value
        types[f"{group}:{label}"] = kind
    return out, types


def _value(raw: bytes, at: int, limit: int, nums: _Numbers, label: str, source: str) -> _Value:
    if at + 2 > limit:
        raise _refuse(source, f"the parameter {label} is cut short")
    kind = struct.unpack_from("b", raw, at)[0]
    n_dims = raw[at + 1]
    if kind not in _TYPES:
        raise _refuse(
            source, f"the parameter {label} has element size {kind}, expected -1, 1, 2 or 4"
        )
    dims = list(raw[at + 2 : at + 2 + n_dims])
    start = at + 2 + n_dims
    nbytes = abs(kind) * math.prod(dims)
    if start + nbytes > limit:
        raise _refuse(
            source,
            f"the parameter {label} declares {nbytes:,} bytes of values ({'x'.join(map(str, dims))}"
            f" elements), more than its record holds",
        )
    data = raw[start : start + nbytes]
    if kind == -1:
        if len(dims) <= 1:
            return _text(data)
        width = dims[0]
        if nbytes == 0:
            return []
        return [_text(data[i : i + width]).strip() for i in range(0, nbytes, width)]
    count = math.prod(dims)
    if kind == 1:
        numbers = [float(b) for b in data]
    elif kind == 2:
        numbers = [float(v) for v in struct.unpack(f"{nums.order}{count}h", data)]
    else:
        numbers = nums.float32s(data, count)
    return numbers[0] if not dims else numbers


def _text(raw: bytes) -> str:
    """Text of a parameter: NUL padding as spaces, control characters as ``?`` (labels end
    up in one-line messages)."""
    text = raw.decode("latin-1").replace("\0", " ")
    return "".join(c if c.isprintable() else "?" for c in text)
