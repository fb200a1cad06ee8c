"""Forms of the management pages: members, a session's sharing, deletions, API tokens.

As with the upload form, the forms check field types only; the services decide (and word)
everything else, and their problems are attached to the field they concern.
"""

from __future__ import annotations

from django import forms

from ujiweb.labs.models import Role
from ujiweb.studies.models import Release, Visibility


class InviteForm(forms.Form):
    who = forms.CharField(
        max_length=254, label="Username or email", help_text="The person needs an account."
    )
    role = forms.ChoiceField(choices=Role.choices, initial=Role.VIEWER)


class RoleForm(forms.Form):
    username = forms.CharField(max_length=150, widget=forms.HiddenInput)
    role = forms.ChoiceField(choices=Role.choices)


class RemoveForm(forms.Form):
    username = forms.CharField(max_length=150, widget=forms.HiddenInput)


class LabChoices(forms.ModelMultipleChoiceField):
    def label_from_instance(self, obj) -> str:
        return obj.name


class VisibilityForm(forms.Form):
    visibility = forms.ChoiceField(choices=Visibility.choices, widget=forms.RadioSelect)
    shared_with = LabChoices(
        queryset=None,
        required=False,
        to_field_name="public_id",
        widget=forms.CheckboxSelectMultiple,
        label="Labs to share with",
        help_text="For “Shared with chosen labs”. Their members read the session; they "
        "change nothing.",
    )
    consortium = forms.ModelChoiceField(
        queryset=None,
        required=False,
        to_field_name="public_id",
        empty_label="—",
        help_text="For the consortium visibility, or an embargo that ends with the consortium. "
        "Only consortia your lab belongs to.",
    )
    embargo_until = forms.DateField(
        required=False,
        widget=forms.DateInput(attrs={"type": "date"}),
        label="Embargo until",
        help_text="Optional, for a private or lab-shared session: from this date on it is read "
        "as set below.",
    )
    release_to = forms.ChoiceField(
        choices=[("", "—"), *Release.choices],
        required=False,
        label="When the embargo ends, visible to",
    )

    def __init__(self, *args, labs, consortia, **kwargs):
        super().__init__(*args, **kwargs)
        self.fields["shared_with"].queryset = labs
        self.fields["consortium"].queryset = consortia


class DeleteForm(forms.Form):
    """A deletion is confirmed by typing the subject's code."""

    confirm = forms.CharField(max_length=64, label="Type the subject code to confirm")

    def __init__(self, *args, code: str, **kwargs):
        super().__init__(*args, **kwargs)
        self.code = code

    def clean_confirm(self):
        value = self.cleaned_data["confirm"].strip()
        if value != self.code:
            raise forms.ValidationError(
                f"Type {self.code} exactly to confirm; nothing was deleted."
            )
        return value


class TokenForm(forms.Form):
    name = forms.CharField(
        max_length=100, label="Name", help_text="What the token is for, e.g. “lab PC uploads”."
    )
