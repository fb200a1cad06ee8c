"""Writes on subjects, sessions and trials.

- :mod:`.subjects`: creating and changing subjects (:class:`SubjectSpec`).
- :mod:`.upload_checks`: reading uploaded files and checking them before anything is stored.
- :mod:`.submission`: :func:`submit_session`, the upload form in one call.
- :mod:`.session_files`: replacing a stored session's files and adding task files.
- :mod:`.session_edits`: a stored session's date, protocol and notes, a trial's labels and
  event frame, and re-running the session (:func:`reprocess_session`).

Each refuses with :class:`ujiweb.problems.Refused` (re-exported here). Import from this
package; the modules are its layout.
"""

from ujiweb.problems import Problem, Refused
from ujiweb.studies.services.session_edits import (
    reprocess_session,
    set_event_frame,
    update_session,
    update_trial,
)
from ujiweb.studies.services.session_files import add_trial, replace_file
from ujiweb.studies.services.subjects import (
    SubjectSpec,
    create_subject,
    subject_problems,
    update_subject,
)
from ujiweb.studies.services.submission import submit_session
from ujiweb.studies.services.upload_checks import (
    DEFAULT_OPTIONS,
    MAX_NAME_LENGTH,
    TrialUpload,
    check_uploads,
    options_problems,
    parse_summary,
)

__all__ = [
    "DEFAULT_OPTIONS",
    "MAX_NAME_LENGTH",
    "SubjectSpec",
    "TrialUpload",
    "Problem",
    "Refused",
    "add_trial",
    "check_uploads",
    "create_subject",
    "options_problems",
    "parse_summary",
    "replace_file",
    "reprocess_session",
    "set_event_frame",
    "submit_session",
    "subject_problems",
    "update_session",
    "update_subject",
    "update_trial",
]
