"""Motion-BIDS (BIDS 1.9, ``motion`` modality): a dataset's recordings and angles as a BIDS
tree, written one recording at a time, and read back.

What goes where (``<sub>``, ``<ses>``, ``<task>``, ``<sys>`` are labels made by
:func:`kinematics.bids.labels.bids_label`; ``<stem>`` is
``sub-<sub>_ses-<ses>_task-<task>_tracksys-<sys>[_run-<n>]``):

Raw data, at the root
    ``dataset_description.json``   :class:`DatasetInfo`: Name, BIDSVersion, DatasetType raw,
                                   License, Authors, Acknowledgements, HowToAcknowledge,
                                   Funding, EthicsApprovals, ReferencesAndLinks (the method
                                   first), DatasetDOI, GeneratedBy (the code version);
                                   and, keys of ours the validator accepts there, Keywords,
                                   AuthorsDetail (name, affiliation, ORCID), DatasetVersion,
                                   ReleaseDate, WithdrawnNotice
    ``README``, ``CHANGES``        the description, the version and any withdrawal notice
    ``participants.tsv`` + ``.json``  one :class:`Participant` a row: ``participant_id``,
                                   ``code`` (the lab's code: the label mapping), ``sex``,
                                   ``age`` (years), ``handedness``, ``hand_length`` and
                                   ``hand_breadth`` (mm)
    ``participants.tsv`` lists only the participants with a recording (BIDS wants a folder
    for each row); ``scans.json`` describes the columns of every ``scans.tsv``
    ``sub-<sub>/sub-<sub>_sessions.tsv`` + ``.json``  ``session_id``, ``session_code``
                                   (the mapping), ``date`` (YYYY-MM-DD), ``protocol``
    ``sub-<sub>/ses-<ses>/sub-<sub>_ses-<ses>_scans.tsv``  one row per recording:
                                   ``filename``, ``role`` (task, ref1, ref2), ``hand``
                                   (right/left), ``cmc34``, ``first_frame``, ``trial_label``,
                                   ``grasp_type`` (Feix 1-33), ``object``, ``repetition``
                                   (:mod:`kinematics.bids.scans`)
    ``.../motion/<stem>_motion.tsv``  marker positions, no header: per marker three ``POS``
                                   channels (x, y, z), mm, 4 decimals, ``n/a`` where missing
    ``.../motion/<stem>_channels.tsv``  name, component, type, tracked_point (the marker),
                                   units, description
    ``.../motion/<stem>_motion.json``  TaskName (the task name as given: the mapping),
                                   SamplingFrequency, TrackingSystemName, Manufacturer,
                                   RecordingDuration (s), MotionChannelCount, POSChannelCount,
                                   TrackedPointsCount
    ``.../motion/sub-<sub>_ses-<ses>_task-<task>[_run-<n>]_events.tsv``  when the recording
                                   has events: onset (s), duration (0: an instant),
                                   trial_type (the event's name), sample (frame from 0);
                                   its columns described in the matching ``_events.json``

Derived angles, in ``derivatives/ujihand/`` (a BIDS derivative dataset of its own)
    ``dataset_description.json``   DatasetType derivative, GeneratedBy (name, version)
    ``sub-<sub>/ses-<ses>/sub-<sub>_ses-<ses>_scans.tsv``  per derived recording the
                                   processing options of its angles: ``side``, ``cmc34``,
                                   ``max_gap`` (frames), ``lowpass_hz`` (Hz, n/a: off),
                                   ``profile``; described in the derivative's ``scans.json``
    ``.../motion/<stem>_motion.tsv``  per angle a ``JNTANG`` channel (component n/a, deg,
                                   tracked_point the joint, 4 decimals =
                                   :data:`kinematics.precision.ANGLE_DECIMALS`), then per
                                   angle a ``MISC`` channel ``<angle>_filled`` (1 where the
                                   angle uses a gap-filled marker sample, else 0), then the
                                   ``MISC`` channel ``quality_flag`` (the per-frame bits)
    ``.../motion/<stem>_channels.tsv``  each channel's meaning and sign in ``description``
    ``.../motion/<stem>_channels.json``  the data dictionary of the channels: what each
                                   MISC channel holds (the validator refuses keys of its own
                                   in ``_motion.json``)
    ``.../motion/<stem>_motion.json``  as in the raw data, plus JNTANGChannelCount and
                                   MISCChannelCount

Output is byte-identical for identical input: fixed decimals, sorted JSON keys, rows in a
fixed order, no clock read.

The official validator (``bids-validator`` 1.15.0) reports no error on these trees, raw and
derived (each checked as a dataset of its own). It warns that the first row of each
``_motion.tsv`` holds "custom columns": it reads that row as a header, though BIDS gives the
motion files none.
"""

from kinematics.bids.build import recording_from_capture, recording_from_task
from kinematics.bids.labels import bids_label, is_bids_label
from kinematics.bids.model import (
    METHOD_REFERENCES,
    Author,
    DatasetInfo,
    Event,
    Participant,
    Recording,
)
from kinematics.bids.reader import iter_recordings, read_bids
from kinematics.bids.writer import write_bids

__all__ = [
    "METHOD_REFERENCES",
    "Author",
    "DatasetInfo",
    "Event",
    "Participant",
    "Recording",
    "bids_label",
    "is_bids_label",
    "iter_recordings",
    "read_bids",
    "recording_from_capture",
    "recording_from_task",
    "write_bids",
]
