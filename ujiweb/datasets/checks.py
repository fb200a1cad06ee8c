"""The checks of what a dataset cites and of its query: each field cleaned, or a
:class:`ujiweb.problems.Problem` naming it and saying what was expected."""

from __future__ import annotations

from django.http import QueryDict
from rest_framework.exceptions import ValidationError

from ujiweb.cohort import filters
from ujiweb.datasets.formats import bare_doi, bare_orcid, doi_problem, orcid_problem
from ujiweb.datasets.models import CITED, Licence
from ujiweb.problems import Problem

MAX_AUTHORS = 200
MAX_KEYWORDS = 50


def _text(problems: list[Problem], field: str, value, *, required: bool, limit: int) -> str:
    text = "" if value is None else str(value).strip()
    if "\x00" in text:
        problems.append(Problem(field, "", "expected text without NUL characters"))
    elif required and not text:
        problems.append(Problem(field, "", "this field is required"))
    elif len(text) > limit:
        problems.append(Problem(field, "", f"at most {limit} characters; got {len(text)}"))
    return text


def clean_authors(raw, problems: list[Problem]) -> list[dict]:
    """``[{"name", "affiliation", "orcid"}]`` from a list of such objects (ORCID optional and
    checked, stored bare)."""
    if not isinstance(raw, list) or not raw:
        problems.append(Problem("authors", "", "expected one or more authors, each with a name"))
        return []
    if len(raw) > MAX_AUTHORS:
        problems.append(Problem("authors", "", f"at most {MAX_AUTHORS} authors"))
        return []
    out = []
    for i, author in enumerate(raw):
        field = f"authors.{i}"
        if not isinstance(author, dict):
            problems.append(Problem(field, "", "expected an object with name, affiliation, orcid"))
            continue
        unknown = sorted(set(author) - {"name", "affiliation", "orcid"})
        if unknown:
            problems.append(Problem(field, "", f"unknown keys {unknown}; expected name, "
                                               "affiliation, orcid"))  # fmt: skip
        name = _text(problems, f"{field}.name", author.get("name"), required=True, limit=200)
        affiliation = _text(
            problems, f"{field}.affiliation", author.get("affiliation"), required=False, limit=300
        )
        orcid = _text(problems, f"{field}.orcid", author.get("orcid"), required=False, limit=60)
        if orcid and (why := orcid_problem(orcid)):
            problems.append(Problem(f"{field}.orcid", "", why))
        out.append({"name": name, "affiliation": affiliation, "orcid": bare_orcid(orcid)})
    return out


def clean_query(raw: str, problems: list[Problem]) -> str:
    """The cohort query as a canonical query string, checked as the exports check it."""
    text = (raw or "").strip().lstrip("?")
    query = QueryDict(text)
    unknown = [name for name in query if name not in filters.NAMES]
    if unknown:
        problems.append(
            Problem(
                "query",
                "",
                f"unknown filter {unknown[0]!r}; the filters are {', '.join(filters.NAMES)}",
            )  # fmt: skip
        )
        return text
    try:
        filters.parse(query)
    except ValidationError as bad:
        for name, messages in bad.detail.items():
            problems.append(Problem("query", "", f"{name}: {messages[0]}"))
    return query.urlencode()


def cited_fields(data: dict, problems: list[Problem]) -> dict:
    """The cleaned :data:`ujiweb.datasets.models.CITED` fields of ``data``."""
    keywords = data.get("keywords") or []
    if isinstance(keywords, str):
        keywords = [k.strip() for k in keywords.split(",")]
    if not isinstance(keywords, list) or len(keywords) > MAX_KEYWORDS:
        problems.append(Problem("keywords", "", f"expected at most {MAX_KEYWORDS} keywords"))
        keywords = []
    keywords = [_text(problems, "keywords", k, required=False, limit=100) for k in keywords]
    licence = str(data.get("licence") or "")
    if licence not in Licence.values:
        problems.append(
            Problem("licence", "", f"expected one of {', '.join(Licence.values)}; got {licence!r}")
        )
    doi = _text(problems, "doi", data.get("doi"), required=False, limit=200)
    if doi and (why := doi_problem(doi)):
        problems.append(Problem("doi", "", why))
    cleaned = {
        "title": _text(problems, "title", data.get("title"), required=True, limit=300),
        "description": _text(
            problems, "description", data.get("description"), required=True, limit=20000
        ),
        "authors": clean_authors(data.get("authors"), problems),
        "licence": licence,
        "how_to_cite": _text(
            problems, "how_to_cite", data.get("how_to_cite"), required=False, limit=2000
        ),
        "funding": _text(problems, "funding", data.get("funding"), required=False, limit=5000),
        "ethics": _text(problems, "ethics", data.get("ethics"), required=False, limit=5000),
        "keywords": [k for k in dict.fromkeys(keywords) if k],
        "doi": bare_doi(doi),
    }
    assert tuple(cleaned) == CITED
    return cleaned
