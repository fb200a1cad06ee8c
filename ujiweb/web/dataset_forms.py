"""The forms of a dataset: what is cited (a new dataset's, or an edit of it), and the cohort
query a new one is made from."""

from __future__ import annotations

import dataclasses

from django import forms

from ujiweb.datasets.models import CITED, Cited, Licence

AUTHORS_HELP = (
    "One author a line, in order: name; affiliation; ORCID iD (optional), e.g. "
    "“Ana Pérez; Universitat Jaume I; 0000-0002-1825-0097”."
)


class CitedForm(forms.Form):
    """What a dataset cites (``ujiweb.datasets.models.CITED``): the edit of a dataset."""

    title = forms.CharField(max_length=300)
    description = forms.CharField(widget=forms.Textarea(attrs={"rows": 4}))
    authors = forms.CharField(widget=forms.Textarea(attrs={"rows": 3}), help_text=AUTHORS_HELP)
    licence = forms.ChoiceField(choices=Licence.choices)
    how_to_cite = forms.CharField(
        required=False,
        widget=forms.Textarea(attrs={"rows": 2}),
        help_text="Left empty, the citation is made from the authors, year, title and DOI.",
    )
    funding = forms.CharField(
        required=False, widget=forms.Textarea(attrs={"rows": 2}), help_text="One a line."
    )
    ethics = forms.CharField(
        required=False, widget=forms.Textarea(attrs={"rows": 2}), label="Ethics statement"
    )
    keywords = forms.CharField(required=False, help_text="Comma-separated.")
    doi = forms.CharField(required=False, label="DOI", help_text="Minted elsewhere: 10.xxxx/...")

    def service_data(self) -> dict:
        """The service's ``data``: authors split into their fields, the rest as typed."""
        d = self.cleaned_data
        authors = []
        for line in d["authors"].splitlines():
            if not line.strip():
                continue
            parts = [p.strip() for p in line.split(";")]
            name, affiliation, orcid = (parts + ["", "", ""])[:3]
            authors.append({"name": name, "affiliation": affiliation, "orcid": orcid})
        keys = ("title", "description", "licence", "how_to_cite", "funding", "ethics", "doi")
        return {**{k: d[k] for k in keys}, "authors": authors, "keywords": d["keywords"]}

    @staticmethod
    def initial_of(cited: Cited) -> dict:
        """The form's initial values showing ``cited`` (the inverse of :meth:`service_data`)."""
        lines = []
        for a in cited.authors:
            parts = [a["name"], a.get("affiliation", ""), a.get("orcid", "")]
            while not parts[-1]:
                parts.pop()
            lines.append("; ".join(parts))
        return {
            **dataclasses.asdict(cited),
            "authors": "\n".join(lines),
            "keywords": ", ".join(cited.keywords),
        }


class DatasetForm(CitedForm):
    """A new dataset: its lab, what it cites, and its cohort query."""

    lab = forms.ChoiceField(label="Lab")
    query = forms.CharField(
        required=False,
        help_text="The cohort: the filters of the Explore page's address, e.g. "
        "grasp_type=1&sex=female (empty: every trial you may read).",
    )
    field_order = ["lab", *CITED]

    def __init__(self, *args, labs=(), **kwargs):
        super().__init__(*args, **kwargs)
        self.fields["lab"].choices = [(str(lab.public_id), lab.name) for lab in labs]

    def service_data(self) -> dict:
        return {**super().service_data(), "query": self.cleaned_data["query"]}
