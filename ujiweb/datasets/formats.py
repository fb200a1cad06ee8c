"""The citation files of a dataset version, and the checks of what is cited.

Everything here is a pure function of what is cited (:class:`ujiweb.datasets.models.Cited`:
a version's as frozen, for its files) and the version's facts (no clock is read, JSON keys
are sorted), so two builds of a version write the same bytes:

- ``datacite.json``: the DataCite metadata kernel (schema 4.5, as the DataCite REST API
  takes its ``attributes``): creators, titles, publisher, publicationYear, types
  (resourceTypeGeneral Dataset), rightsList (SPDX), descriptions, version, subjects,
  contributors (the contributing labs), fundingReferences, dates, and the method cited as
  relatedIdentifiers / relatedItems;
- ``CITATION.cff``: Citation File Format 1.2.0, ``type: dataset``;
- ``manifest.tsv``: every other file with its size (bytes) and SHA-256.
"""

from __future__ import annotations

import json
import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

from ujiweb.datasets.models import LICENCE_URLS, Cited, Licence

#: The method, cited by every dataset (docs/method.md, "Sources").
METHOD_DOI = "10.13140/RG.2.2.13115.21282"
METHOD_PAPER = {
    "title": "Validity of a simple videogrammetric method to measure the movement of all hand "
    "segments for clinical purposes",
    "authors": ("Sancho-Bru, J. L.", "Jarque-Bou, N. J.", "Vergara, M.", "Pérez-González, A."),
    "journal": "Proceedings of the Institution of Mechanical Engineers, Part H",
    "year": "2014",
    "volume": "228",
    "issue": "2",
    "pages": ("182", "189"),
}
METHOD_TEXT = (
    "Sancho-Bru JL, Jarque-Bou NJ, Vergara M, Pérez-González A (2014). Validity of a simple "
    "videogrammetric method to measure the movement of all hand segments for clinical "
    "purposes. Proc Inst Mech Eng H 228(2):182-189; adapted to the Vicon Upper Limb model in "
    f"the UJI-Hand Toolbox, doi:{METHOD_DOI}."
)

_ORCID = re.compile(r"^\d{4}-\d{4}-\d{4}-\d{3}[\dX]$")
_DOI = re.compile(r"^10\.\d{4,9}/[^\s]+$")


def bare_orcid(text: str) -> str:
    """``0000-0002-1825-0097`` from that or ``https://orcid.org/0000-...``."""
    text = text.strip()
    for prefix in ("https://orcid.org/", "http://orcid.org/", "orcid.org/"):
        if text.lower().startswith(prefix):
            return text[len(prefix) :]
    return text


def orcid_problem(text: str) -> str:
    """Why ``text`` is no ORCID iD (``""`` when it is one): four groups of four digits, the
    last character a digit or X, whose ISO 7064 11-2 check digit matches."""
    orcid = bare_orcid(text)
    if not _ORCID.match(orcid):
        return f"expected an ORCID iD such as 0000-0002-1825-0097; got {text[:80]!r}"
    digits = orcid.replace("-", "")
    total = 0
    for d in digits[:-1]:
        total = (total + int(d)) * 2
    check = (12 - total % 11) % 11
    if digits[-1] != ("X" if check == 10 else str(check)):
        return f"{orcid} is no ORCID iD: its check digit does not match (mistyped?)"
    return ""


def bare_doi(text: str) -> str:
    """``10.xxxx/...`` from that, ``doi:10...`` or ``https://doi.org/10...``."""
    text = text.strip()
    for prefix in ("https://doi.org/", "http://doi.org/", "https://dx.doi.org/", "doi:"):
        if text.lower().startswith(prefix):
            return text[len(prefix) :]
    return text


def doi_problem(text: str) -> str:
    """Why ``text`` is no DOI (``""`` when it is one)."""
    if not _DOI.match(bare_doi(text)):
        return f"expected a DOI such as 10.5281/zenodo.1234567; got {text[:80]!r}"
    return ""


@dataclass(frozen=True)
class Facts:
    """What a version's citation files say about it, besides the dataset's own fields."""

    version: int
    issued: str  # YYYY-MM-DD, the day it was frozen
    labs: tuple[str, ...]  # contributing labs, sorted
    counts: dict  # labs, subjects, sessions, trials
    withdrawn: str  # the withdrawal notice, "" when none
    code_version: str
    publisher: str  # the dataset's lab


def citation_text(cited: Cited, facts: Facts) -> str:
    """The citation the page shows and the files repeat: the dataset's own, or one made
    from the authors, year, title, version, publisher and DOI."""
    if cited.how_to_cite.strip():
        return cited.how_to_cite.strip()
    names = "; ".join(a["name"] for a in cited.authors) or facts.publisher
    doi = f" https://doi.org/{cited.doi}" if cited.doi else ""
    return (
        f"{names} ({facts.issued[:4]}). {cited.title} (version {facts.version}) "
        f"[Data set]. {facts.publisher}.{doi}"
    )


def withdrawn_notice(sessions: int, last_date: str) -> str:
    if not sessions:
        return ""
    word = "session was" if sessions == 1 else "sessions were"
    return (
        f"{sessions} {word} withdrawn from this version (consent withdrawn), the last on "
        f"{last_date}; their data are no longer in its files."
    )


def _lines(text: str) -> list[str]:
    return [line.strip() for line in text.splitlines() if line.strip()]


def datacite(cited: Cited, facts: Facts) -> dict:
    licence = Licence(cited.licence)
    creators = []
    for a in cited.authors:
        creator: dict = {"name": a["name"], "nameType": "Personal"}
        if a.get("affiliation"):
            creator["affiliation"] = [{"name": a["affiliation"]}]
        if a.get("orcid"):
            creator["nameIdentifiers"] = [
                {
                    "nameIdentifier": f"https://orcid.org/{a['orcid']}",
                    "nameIdentifierScheme": "ORCID",
                    "schemeUri": "https://orcid.org",
                }
            ]
        creators.append(creator)
    descriptions = [{"description": cited.description, "descriptionType": "Abstract"}]
    descriptions.append(
        {
            "description": f"Contributing labs: {', '.join(facts.labs)}. "
            f"{facts.counts['subjects']} subjects, {facts.counts['sessions']} sessions, "
            f"{facts.counts['trials']} trials. Joint angles in degrees (signs in the angle "
            f"dictionary), marker positions in millimetres. Method: {METHOD_TEXT}",
            "descriptionType": "TechnicalInfo",
        }
    )
    if facts.withdrawn:
        descriptions.append({"description": facts.withdrawn, "descriptionType": "Other"})
    out: dict = {
        "creators": creators,
        "titles": [{"title": cited.title}],
        "publisher": {"name": facts.publisher},
        "publicationYear": facts.issued[:4],
        "types": {"resourceTypeGeneral": "Dataset", "resourceType": "Hand kinematics"},
        "rightsList": [
            {
                "rights": licence.label,
                "rightsUri": LICENCE_URLS[licence],
                "rightsIdentifier": licence.value,
                "rightsIdentifierScheme": "SPDX",
                "schemeUri": "https://spdx.org/licenses/",
            }
        ],
        "descriptions": descriptions,
        "version": str(facts.version),
        "subjects": [{"subject": k} for k in cited.keywords],
        "contributors": [
            {"name": lab, "nameType": "Organizational", "contributorType": "DataCollector"}
            for lab in facts.labs
        ],
        "fundingReferences": [{"funderName": line} for line in _lines(cited.funding)],
        "dates": [{"date": facts.issued, "dateType": "Issued"}],
        "relatedIdentifiers": [
            {
                "relatedIdentifier": METHOD_DOI,
                "relatedIdentifierType": "DOI",
                "relationType": "References",
                "resourceTypeGeneral": "Text",
            }
        ],
        "relatedItems": [
            {
                "relatedItemType": "JournalArticle",
                "relationType": "References",
                "titles": [{"title": METHOD_PAPER["title"]}],
                "creators": [{"name": n, "nameType": "Personal"} for n in METHOD_PAPER["authors"]],
                "publicationYear": METHOD_PAPER["year"],
                "volume": METHOD_PAPER["volume"],
                "issue": METHOD_PAPER["issue"],
                "firstPage": METHOD_PAPER["pages"][0],
                "lastPage": METHOD_PAPER["pages"][1],
                "publisher": METHOD_PAPER["journal"],
            }
        ],
        "language": "en",
    }
    if cited.doi:
        out["doi"] = cited.doi
        out["identifiers"] = [{"identifier": cited.doi, "identifierType": "DOI"}]
    return out


def json_bytes(data) -> bytes:
    return (json.dumps(data, indent=2, sort_keys=True, ensure_ascii=False) + "\n").encode()


def _yaml_text(text: str) -> str:
    # A JSON string is a valid YAML double-quoted scalar.
    return json.dumps(text, ensure_ascii=False)


def citation_cff(cited: Cited, facts: Facts) -> bytes:
    lines = [
        "cff-version: 1.2.0",
        f"message: {_yaml_text('If you use this dataset, please cite it as below.')}",
        "type: dataset",
        f"title: {_yaml_text(cited.title)}",
        f"version: {_yaml_text(str(facts.version))}",
        f"date-released: {_yaml_text(facts.issued)}",
        f"license: {_yaml_text(cited.licence)}",
        f"abstract: {_yaml_text(cited.description)}",
        "authors:",
    ]
    authors = cited.authors or [{"name": facts.publisher}]
    for a in authors:
        lines.append(f"  - name: {_yaml_text(a['name'])}")
        if a.get("affiliation"):
            lines.append(f"    affiliation: {_yaml_text(a['affiliation'])}")
        if a.get("orcid"):
            lines.append(f"    orcid: {_yaml_text('https://orcid.org/' + a['orcid'])}")
    if cited.doi:
        lines.append(f"doi: {_yaml_text(cited.doi)}")
    if cited.keywords:
        lines.append("keywords:")
        lines += [f"  - {_yaml_text(k)}" for k in cited.keywords]
    lines += [
        "references:",
        "  - type: article",
        f"    title: {_yaml_text(METHOD_PAPER['title'])}",
        "    authors:",
        *[f"      - name: {_yaml_text(n)}" for n in METHOD_PAPER["authors"]],
        f"    journal: {_yaml_text(METHOD_PAPER['journal'])}",
        f"    year: {METHOD_PAPER['year']}",
        f"    volume: {METHOD_PAPER['volume']}",
        f"    issue: {METHOD_PAPER['issue']}",
        f"    start: {METHOD_PAPER['pages'][0]}",
        f"    end: {METHOD_PAPER['pages'][1]}",
        "  - type: software",
        f"    title: {_yaml_text('UJI-Hand Toolbox')}",
        "    authors:",
        f"      - name: {_yaml_text('UJI-Hand Toolbox authors')}",
        f"    doi: {_yaml_text(METHOD_DOI)}",
    ]
    return ("\n".join(lines) + "\n").encode()


def manifest_tsv(entries: Iterable[tuple[str, int, str]]) -> bytes:
    """``file``, ``size`` (bytes) and ``sha256`` of each ``(path, size, sha256)``, by path."""
    rows = ["file\tsize\tsha256"]
    rows += [f"{path}\t{size}\t{digest}" for path, size, digest in sorted(entries)]
    return ("\n".join(rows) + "\n").encode()


def readme(cited: Cited, facts: Facts, files: Sequence[tuple[str, str]]) -> bytes:
    """``README.txt``: what the dataset is, how to cite it, and what each file holds."""
    title = f"{cited.title}, version {facts.version}"
    parts = [
        title,
        "=" * len(title),
        "",
        cited.description.strip(),
        "",
        f"Licence: {cited.licence}. Released {facts.issued} by {facts.publisher}.",
        f"Contributing labs: {', '.join(facts.labs) or 'none'}.",
        f"Counts: {facts.counts['labs']} labs, {facts.counts['subjects']} subjects, "
        f"{facts.counts['sessions']} sessions, {facts.counts['trials']} trials.",
    ]
    if facts.withdrawn:
        parts += ["", facts.withdrawn]
    parts += ["", "How to cite", "-----------", citation_text(cited, facts), "", "Method:"]
    parts += [METHOD_TEXT, "", "Files", "-----"]
    parts += [f"{path:<34} {what}" for path, what in files]
    return ("\n".join(parts) + "\n").encode()
