"""JSON from clients, refused with a 400 naming the field when Python cannot hold it safely.

Two kinds of JSON parse but break later: text nested thousands of levels deep (the parser,
and every later walk of the data, recurses until ``RecursionError``), and a string holding a
lone surrogate (``"\\ud800"``), which is valid JSON but no character: it cannot be encoded to
UTF-8, so the database, the error message that quotes it and the response all fail. Both are
refused here, where the JSON is read, before any field sees them.
"""

from __future__ import annotations

import json

from rest_framework import parsers, serializers
from rest_framework.exceptions import ValidationError

#: No request of the API needs more; the deepest documented body is three levels deep.
MAX_DEPTH = 32


def check(data, field: str = "") -> None:
    """Raise ValidationError naming the first place of ``data`` (parsed JSON) nested deeper
    than MAX_DEPTH or holding a string that is not valid Unicode. Iterative: no recursion."""
    stack = [(data, field, 0)]
    while stack:
        value, where, depth = stack.pop()
        if depth > MAX_DEPTH:
            raise ValidationError({where: [f"JSON nested more than {MAX_DEPTH} levels deep"]})
        if isinstance(value, dict):
            items = list(value.items())
            for key, _ in items:
                _check_text(key, where)
        elif isinstance(value, list):
            items = list(enumerate(value))
        else:
            if isinstance(value, str):
                _check_text(value, where)
            continue
        for key, item in items:
            stack.append((item, f"{where}.{key}" if where else str(key), depth + 1))


def _check_text(text: str, where: str) -> None:
    try:
        text.encode("utf-8")
    except UnicodeEncodeError:
        raise ValidationError(
            {where: ["text holding a lone surrogate (an escape such as \\ud800), not a character"]}
        ) from None


def loads(text, field: str = ""):
    """``json.loads`` that refuses, naming ``field``, what :func:`check` refuses."""
    try:
        data = json.loads(text)
    except RecursionError:
        raise ValidationError({field: [f"JSON nested more than {MAX_DEPTH} levels deep"]}) from None
    check(data, field)
    return data


class JSONParser(parsers.JSONParser):
    """REST framework's JSON parser, with :func:`check` applied to the body."""

    def parse(self, stream, media_type=None, parser_context=None):
        try:
            data = super().parse(stream, media_type, parser_context)
        except RecursionError:
            raise ValidationError(
                {"": [f"the body's JSON is nested more than {MAX_DEPTH} levels deep"]}
            ) from None
        check(data)
        return data


class JSONField(serializers.JSONField):
    """A form field holding JSON text (``binary=True``), read with :func:`loads`."""

    def to_internal_value(self, data):
        if isinstance(data, bytes | str):
            try:
                text = data.decode() if isinstance(data, bytes) else data
                return loads(text, self.field_name)
            except ValidationError:
                raise
            except ValueError:  # not JSON, or bytes that are not UTF-8
                self.fail("invalid")
        return super().to_internal_value(data)
