"""What a Motion-BIDS tree holds, as frozen dataclasses: the dataset, its participants and
its recordings. :func:`kinematics.bids.write_bids` writes them, :func:`kinematics.bids.read_bids`
reads them back; the mapping to files is in the package docstring.

Arrays are time-first, float64: positions ``(n_frames, n_markers, 3)`` in millimetres in the
lab frame as measured, angles ``(n_frames, n_angles)`` in degrees with the signs of the angle
dictionary (:mod:`kinematics.angles`). NaN marks a missing sample.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from kinematics.options import ProcessOptions

__all__ = ["Author", "DatasetInfo", "Event", "Participant", "Recording"]

#: The method: the UJI-Hand model and its adaptation to the Vicon Upper Limb model, always
#: first in ReferencesAndLinks (docs/method.md, "Sources").
METHOD_REFERENCES: tuple[str, ...] = (
    "Sancho-Bru JL, Jarque-Bou NJ, Vergara M, Perez-Gonzalez A (2014). Validity of a simple "
    "videogrammetric method to measure the movement of all hand segments for clinical "
    "purposes. Proc Inst Mech Eng H 228(2):182-189.",
    "UJI-Hand Toolbox: the UJI-Hand model adapted to the Vicon Upper Limb model. "
    "doi:10.13140/RG.2.2.13115.21282",
)


@dataclass(frozen=True)
class Author:
    """One author of a dataset. ``orcid`` is the bare identifier (``0000-0002-1825-0097``)."""

    name: str
    affiliation: str = ""
    orcid: str = ""


@dataclass(frozen=True)
class DatasetInfo:
    """The dataset as a whole: ``dataset_description.json``, ``README`` and ``CHANGES``.

    Attributes
    ----------
    name : str
        The dataset's title (``Name``).
    licence_spdx : str
        SPDX licence identifier (``License``), e.g. ``"CC-BY-4.0"``.
    authors : tuple of Author
        In order of authorship.
    how_to_acknowledge : str
        How to cite the dataset (``HowToAcknowledge``); the method is cited apart.
    references_and_links : tuple of str
        Further references (``ReferencesAndLinks``); :data:`METHOD_REFERENCES` come first
        in the file and are not repeated here when read back.
    code_version : str
        Version of the code that computed the angles (``GeneratedBy``).
    readme : str
        The description of the dataset in ``README``, under the title; the withdrawal
        notice and a paragraph on the files, units and signs follow it.
    changes : str
        Text of ``CHANGES``; one is made from ``version`` when empty.
    funding : tuple of str
        Funding sources (``Funding``).
    ethics : tuple of str
        Ethics approvals (``EthicsApprovals``).
    keywords : tuple of str
        Keywords (``Keywords``).
    doi : str
        DOI minted elsewhere (``DatasetDOI``, written as ``doi:<doi>``), ``""`` when none.
    version : str
        Version label of the dataset (e.g. ``"1"``), in ``CHANGES`` and the description.
    release_date : str
        ISO date of the version (``YYYY-MM-DD``) for ``CHANGES``; ``""`` when unknown (no
        clock is read: identical input gives identical files).
    withdrawn_notice : str
        Sentence saying which data were withdrawn and when (consent withdrawn), ``""`` when
        none; written in ``README`` and ``CHANGES``.
    acknowledgements : str
        Contributing labs and other credits (``Acknowledgements``).
    """

    name: str
    licence_spdx: str
    authors: tuple[Author, ...] = ()
    how_to_acknowledge: str = ""
    references_and_links: tuple[str, ...] = ()
    code_version: str = ""
    readme: str = ""
    changes: str = ""
    funding: tuple[str, ...] = ()
    ethics: tuple[str, ...] = ()
    keywords: tuple[str, ...] = ()
    doi: str = ""
    version: str = ""
    release_date: str = ""
    withdrawn_notice: str = ""
    acknowledgements: str = ""


@dataclass(frozen=True)
class Participant:
    """One row of ``participants.tsv``.

    ``code`` is the subject code as the lab uses it (any text); its BIDS label comes from
    :func:`kinematics.bids.labels.bids_label`. ``sex`` is ``"F"``, ``"M"``, ``"O"`` (other)
    or ``""`` (unknown); ``handedness`` ``"R"``, ``"L"``, ``"A"`` (ambidextrous) or ``""``.
    Ages in years, hand length (wrist crease to the tip of the middle finger) and breadth
    (across the metacarpal heads) in millimetres; None when unknown.
    """

    code: str
    sex: str = ""
    age_years: float | None = None
    handedness: str = ""
    hand_length_mm: float | None = None
    hand_breadth_mm: float | None = None


@dataclass(frozen=True)
class Event:
    """A named instant of a recording: ``frame`` counts from the recording's first sample
    (0), so its onset is ``frame / sampling_hz`` seconds."""

    name: str
    frame: int


@dataclass(frozen=True)
class Recording:
    """One task capture of one subject, with its angles.

    Attributes
    ----------
    subject : str
        The participant's ``code``.
    session : str
        Session label as the lab uses it (any text; mapped to a BIDS label).
    task : str
        Task name (any text; ``TaskName``; mapped to a BIDS label).
    run : int or None
        Run number (``run-<n>``) when a subject does the same task more than once in a
        session; None for a single run.
    tracking_system : str
        Tracking system label (``tracksys-<label>``), e.g. ``"vicon"``.
    manufacturer : str
        ``Manufacturer``, ``""`` when unknown.
    sampling_hz : float
        Frame rate, Hz.
    marker_names : tuple of str
        Marker names, one per ``positions[:, j]``.
    positions : ndarray, shape (n_frames, n_markers, 3)
        Marker positions, mm, lab frame as measured; NaN where missing.
    angle_names : tuple of str
        Angle names (those of :mod:`kinematics.angles` get their description from it).
    angles : ndarray, shape (n_frames, n_angles)
        Degrees; NaN where not computed. ``n_angles`` may be 0 (no derivative written).
    filled : ndarray of bool, shape (n_frames, n_angles)
        True where an angle uses a gap-filled marker sample.
    quality_flags : ndarray of uint8, shape (n_frames,)
        Per frame, the quality flag bits (1 segment length, 2 exchange, 4 ghost, 8 beyond a
        limit, added up; 0 nothing found).
    events : tuple of Event
        Named instants, in any order (written sorted by frame, then name).
    side : str
        ``"right"`` or ``"left"``: the hand recorded.
    cmc34 : str
        How the CMC3/CMC4 markers were obtained: ``"measured"``, ``"interpolated"`` (also
        taken as ``"interpolate"``, the processing option's word) or ``""`` when not
        recorded.
    angle_descriptions : tuple of str
        Meaning and sign of each angle; empty to take them from :mod:`kinematics.angles`
        (every name must then be in it).
    first_frame : int
        Frame number of the first sample in the original capture.
    label : str
        Free text describing the trial (e.g. its grasp and object), ``""`` when none.
    role : str
        ``"task"``, or ``"ref1"`` / ``"ref2"`` for the session's static references (give
        them as recordings too, with their own task names, so that the tree can be
        processed again elsewhere).
    grasp_type : int or None
        The trial's grasp, a number of the Feix taxonomy (1 to 33); None when not recorded.
    object_name : str
        The object grasped, ``""`` when none.
    repetition : int or None
        Which repetition of its task the trial is (from 1); None when not recorded.
    session_date : str
        The session's date, ISO ``YYYY-MM-DD``; ``""`` when not recorded. The same for every
        recording of a session.
    protocol : str
        The session's protocol, ``""`` when none; the same for every recording of a session.
    options : ProcessOptions or None
        The processing options the angles were computed with (side and CMC3/CMC4 as asked
        for, maximum gap in frames, low-pass cut-off in Hz or None for off, marker-set
        profile); None when not recorded. Only recordings with angles carry them.
    """

    subject: str
    session: str
    task: str
    run: int | None
    tracking_system: str
    sampling_hz: float
    marker_names: tuple[str, ...]
    positions: np.ndarray
    angle_names: tuple[str, ...] = ()
    angles: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    filled: np.ndarray = field(default_factory=lambda: np.zeros((0, 0), bool))
    quality_flags: np.ndarray = field(default_factory=lambda: np.zeros(0, np.uint8))
    events: tuple[Event, ...] = ()
    side: str = "right"
    cmc34: str = ""
    manufacturer: str = ""
    angle_descriptions: tuple[str, ...] = ()
    first_frame: int = 1
    label: str = ""
    role: str = "task"
    grasp_type: int | None = None
    object_name: str = ""
    repetition: int | None = None
    session_date: str = ""
    protocol: str = ""
    options: ProcessOptions | None = None

    @property
    def n_frames(self) -> int:
        return int(self.positions.shape[0])
