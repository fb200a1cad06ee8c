"""What the writes on subjects, sessions and trials refuse, field by field."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass


@dataclass(frozen=True)
class UploadProblem:
    """One problem with the form, for display next to the field it concerns.

    ``field`` is ``"ref1"``, ``"ref2"``, ``"trials.<i>"`` (the i-th task, from 0),
    ``"subject"``, ``"options"`` or ``""`` for the whole session.
    """

    field: str
    file_name: str
    message: str


class UploadRejected(Exception):
    """The upload cannot be processed; nothing was stored or queued."""

    def __init__(self, problems: Sequence[UploadProblem]):
        self.problems = list(problems)
        super().__init__("; ".join(p.message for p in self.problems))

    def for_field(self, field: str) -> list[str]:
        return [p.message for p in self.problems if p.field == field]
