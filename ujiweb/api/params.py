"""Query parameters of the list and result endpoints, checked with messages that say what to
send. A bad value is a 400 naming the parameter, never an empty list or a 500."""

from __future__ import annotations

import datetime as dt
import uuid
from collections.abc import Iterable

from rest_framework.exceptions import ValidationError


def refuse_unknown(query, accepted: Iterable[str]) -> None:
    """A 400 naming every query parameter of ``query`` not in ``accepted``, and listing the
    accepted ones: an ignored parameter (``?sex=female`` where no such filter exists) would
    answer a different question than the one asked, without saying so."""
    names = list(dict.fromkeys(accepted))
    unknown = [name for name in query if name not in names]
    # A NUL character is no text the database stores or compares: refused here, for every
    # parameter, instead of failing in the query.
    with_nul = [name for name in query if any("\x00" in v for v in query.getlist(name))]
    if with_nul and not unknown:
        raise ValidationError({name: ["the value contains a NUL character"] for name in with_nul})
    if not unknown:
        return
    takes = ", ".join(names) if names else "no query parameters"
    raise ValidationError(
        {
            name: [f"unknown query parameter {name!r}; this endpoint accepts {takes}"]
            for name in unknown
        }
    )


class Params:
    def __init__(self, request):
        self.query = request.query_params

    def _raw(self, name: str) -> str | None:
        value = self.query.get(name)
        if value is not None:
            self._printable(name, value)
        if value is None or value.strip() == "":
            return None
        return value.strip()

    def _printable(self, name: str, value: str) -> None:
        # PostgreSQL text holds no NUL: a filter on one would fail in the database.
        if "\x00" in value:
            raise self._bad(name, "text without NUL characters (%00)", value)

    def _bad(self, name: str, expected: str, got: str):
        return ValidationError({name: [f"expected {expected}; got {got[:80]!r}"]})

    def uuid(self, name: str) -> uuid.UUID | None:
        raw = self._raw(name)
        if raw is None:
            return None
        try:
            return uuid.UUID(raw)
        except ValueError:
            raise self._bad(name, "an id (a UUID such as 3f2c...-...)", raw) from None

    def integer(self, name: str, lo: int, hi: int) -> int | None:
        raw = self._raw(name)
        if raw is None:
            return None
        try:
            value = int(raw)
        except ValueError:
            value = None
        if value is None or not lo <= value <= hi:
            raise self._bad(name, f"a whole number from {lo} to {hi}", raw)
        return value

    def date(self, name: str) -> dt.date | None:
        raw = self._raw(name)
        if raw is None:
            return None
        try:
            return dt.date.fromisoformat(raw)
        except ValueError:
            raise self._bad(name, "a date as YYYY-MM-DD", raw) from None

    def choice(self, name: str, choices) -> str | None:
        raw = self._raw(name)
        if raw is None:
            return None
        if raw not in choices:
            raise self._bad(name, f"one of {', '.join(choices)}", raw)
        return raw

    def text(self, name: str, max_length: int = 200) -> str | None:
        raw = self._raw(name)
        if raw is not None and len(raw) > max_length:
            raise self._bad(name, f"at most {max_length} characters", raw)
        return raw

    def boolean(self, name: str) -> bool | None:
        raw = self._raw(name)
        if raw is None:
            return None
        if raw.lower() in ("true", "1", "yes"):
            return True
        if raw.lower() in ("false", "0", "no"):
            return False
        raise self._bad(name, "true or false", raw)

    def words(self, name: str, max_items: int = 200) -> list[str] | None:
        """A comma-separated list (the parameter may also repeat), in order, without repeats."""
        for raw in self.query.getlist(name):
            self._printable(name, raw)
        values = [v for raw in self.query.getlist(name) for v in raw.split(",")]
        out = list(dict.fromkeys(v.strip() for v in values if v.strip()))
        if not out:
            return None
        if len(out) > max_items:
            raise self._bad(name, f"at most {max_items} values", ",".join(out))
        return out

    def sha256s(self, name: str) -> list[str] | None:
        out = self.words(name, max_items=500)
        for value in out or ():
            if len(value) != 64 or any(c not in "0123456789abcdef" for c in value.lower()):
                raise self._bad(name, "SHA-256 checksums, 64 hexadecimal digits each", value)
        return [v.lower() for v in out] if out else None
