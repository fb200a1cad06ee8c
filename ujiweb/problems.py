"""What a refused write says, for every service: :class:`Refused` with its :class:`Problem`\\ s.

A service that will not do what it was asked (an upload whose files are unreadable, a label
too long, a sharing choice that contradicts itself) raises :class:`Refused` before changing
anything. The pages show each problem next to the field it names; the API answers 422 with
the same messages (``ujiweb.api.errors``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass


@dataclass(frozen=True)
class Problem:
    """One problem, for display next to the field it concerns.

    ``field`` names the input: for a session ``"ref1"``, ``"ref2"``, ``"trials.<i>"`` (the
    i-th task, from 0), ``"subject"``, ``"options"``; for sharing ``"visibility"``,
    ``"shared_with"``, ``"consortium"``, ``"embargo_until"``, ``"release_to"``; ``""`` for
    the whole request. ``file_name`` is the file concerned, or ``""``. ``overridable``
    problems come from the quality checks of an upload (a moving or swapped reference, a
    static task, a file already stored for the subject): the data can be processed, and a
    user who knows better may store it anyway, with a reason. Others cannot be overridden.
    """

    field: str
    file_name: str
    message: str
    overridable: bool = False


class Refused(Exception):
    """The write cannot be done as asked; nothing was stored, changed or queued."""

    def __init__(self, problems: Sequence[Problem]):
        self.problems = list(problems)
        super().__init__("; ".join(p.message for p in self.problems))

    def for_field(self, field: str) -> list[str]:
        return [p.message for p in self.problems if p.field == field]

    @property
    def overridable(self) -> bool:
        """Every problem may be overridden ("store anyway", with a reason)."""
        return bool(self.problems) and all(p.overridable for p in self.problems)
