"""Who may do what to a session, tried for real: role x visibility x action, over the pages, the
file downloads and the API.

Lab A owns one processed session. Its members are a manager, a contributor and a viewer.
Lab B is the lab the session is shared with, lab C is in A's consortium (B is not), lab D is
unrelated; one user belongs to no lab, and one is not signed in. For each visibility the
session can have, every one of them tries every action, and the answer must be what the
rules (restated here, independently of the policy module) say:

- *missing* (404) when the user may not read the session: its existence is not revealed,
  whatever the action, so a 403 here would be a failure;
- *forbidden* (403) when they read it but their role in lab A does not allow the change;
- *login* (a redirect to the login page, 401 for the API) when not signed in;
- *allowed* otherwise (any other answer below 500, e.g. 200, 302, 409).

Lab A also has a dataset whose version 1 holds the session: the version is read by exactly
those who read every session in it (here, the session's readers), the dataset by lab A's
members and the version's readers; creating, editing and freezing datasets is for lab A's managers.

Made-up ids of every kind are missing for everybody, owners included.
"""

from __future__ import annotations

import datetime as dt
import io
import uuid
from collections.abc import Callable
from dataclasses import dataclass

import pandas as pd
import pyarrow.parquet as pq
import pytest
from django.test import Client
from django.urls import reverse
from django.utils import timezone
from rest_framework.test import APIClient

from ujiweb.api import services as tokens
from ujiweb.audit.models import AuditAction, AuditEvent
from ujiweb.datasets import services as datasets
from ujiweb.datasets.tasks import build_version
from ujiweb.events import services as events
from ujiweb.labs.models import Consortium, Role
from ujiweb.processing.tasks import process_run
from ujiweb.sharing import services as sharing
from ujiweb.studies.models import Release, Session, Visibility

pytestmark = pytest.mark.django_db

OWNERS = {"manager": Role.MANAGER, "contributor": Role.CONTRIBUTOR, "viewer": Role.VIEWER}
OTHERS = ("shared_lab", "consortium", "outsider", "no_lab")
SIGNED_IN = (*OWNERS, *OTHERS)
PERSONAS = (*SIGNED_IN, "anonymous")

#: Who besides lab A's members reads the session, per visibility (the rules, restated).
READERS: dict[str, set[str]] = {
    "private": set(),
    "shared with lab B": {"shared_lab"},
    "consortium": {"consortium"},
    "public": set(OTHERS),
    "embargo to the public, pending": set(),
    "embargo to the public, ended": set(OTHERS),
    "shared with lab B, embargo to the consortium ended": {"shared_lab", "consortium"},
}
#: Roles of lab A allowed each change.
CHANGERS = {
    "contribute": {"manager", "contributor"},
    "share": {"manager"},
    "delete": {"manager"},
    "publish": {"manager"},  # create a dataset of the lab, edit it, freeze a version
    "publish-lab": {"manager"},
}


def expected(persona: str, visibility: str, need: str) -> str:
    """Lab A's dataset holds the one session: its version is read by exactly the session's
    readers (every session in it), the dataset by its lab's members and the version's
    readers; creating a dataset names lab A itself, unseen by non-members."""
    if persona == "anonymous":
        return "login"
    member = persona in OWNERS
    lab_only = need in ("member", "publish-lab")
    reads = member if lab_only else member or persona in READERS[visibility]
    if not reads:
        return "missing"
    if need in ("view", "member"):
        return "allowed"
    return "allowed" if persona in CHANGERS[need] else "forbidden"


@dataclass(frozen=True)
class Try:
    """One action: ``need`` is view, member (lab pages), contribute, share or delete."""

    name: str
    channel: str  # page, file, api, api-list
    need: str
    method: str
    url: Callable[[dict], str]
    data: dict | None = None


def page(name, *keys):
    return lambda w: reverse(name, args=[w[k] for k in keys])


def api(path: str):
    return lambda w: "/api/v1/" + path.format(**w)


NOTE = {"notes": "n"}
FILE = "manifest.tsv"
VERSION = "datasets/{dataset}/versions/1/"
NEW_DATASET = {
    "lab": "{lab}",  # filled in by send()
    "title": "T",
    "description": "D",
    "authors": [{"name": "A"}],
    "licence": "CC0-1.0",
}


CITED = {"title": "A", "description": "B", "authors": "C", "licence": "CC0-1.0"}


def version_page(name, *extra):
    return lambda w: reverse(name, args=[w["dataset"], 1, *extra])


AGGREGATE = "summaries/aggregate/?group_by=trial_id&statistic=mean"
CURVE_AGGREGATE = "curves/?points=3&aggregate=trial_id"
EVENTS = {"events": {"onset": 10}}  # what the world has already: every try leaves it so
BOGUS = {"visibility": "private", "release_to": "public"}
TRIES = [
    # pages
    Try("lab page", "page", "member", "get", page("web:lab", "lab")),
    Try("members page", "page", "member", "get", page("web:lab-members", "lab")),
    Try("session page", "page", "view", "get", page("web:session", "session")),
    Try("session status", "page", "view", "get", page("web:session-status", "session")),
    Try("trial page", "page", "view", "get", page("web:trial", "trial")),
    Try("trial angles data", "page", "view", "get", page("web:trial-angles", "result")),
    Try("trial markers data", "page", "view", "get", page("web:trial-markers", "result")),
    Try(
        "trial envelope data",
        "page",
        "view",
        "get",
        lambda w: reverse("web:trial-envelope", args=[w["result"]]) + "?bucket=1",
    ),
    Try("trial summary CSV", "page", "view", "get", page("web:trial-summary-csv", "result")),
    Try("edit trial labels", "page", "contribute", "post", page("web:trial-edit", "trial")),
    Try("add a task file", "page", "contribute", "post", page("web:session-add-task", "session")),
    Try("re-run", "page", "contribute", "post", page("web:session-rerun", "session")),
    Try("replace a file", "page", "contribute", "post", page("web:session-replace", "session")),
    Try("sharing form", "page", "share", "get", page("web:session-sharing", "session")),
    Try("delete session page", "page", "delete", "get", page("web:session-delete", "session")),
    Try("delete subject page", "page", "delete", "get", page("web:subject-delete", "subject")),
    # file downloads
    Try("download Ref1", "file", "view", "get", page("files:download", "ref1")),
    Try("download .mot", "file", "view", "get", page("files:download", "mot")),
    Try("session bundle", "file", "view", "get", page("files:bundle", "session")),
    Try("run bundle", "file", "view", "get", page("files:run-bundle", "run")),
    # API reads
    Try("API session", "api", "view", "get", api("sessions/{session}/")),
    Try("API subject", "api", "view", "get", api("subjects/{subject}/")),
    Try("API trial", "api", "view", "get", api("trials/{trial}/")),
    Try("API angles JSON", "api", "view", "get", api("trials/{trial}/angles/")),
    Try("API angles CSV", "api", "view", "get", api("trials/{trial}/angles/?format=csv")),
    Try("API angles Arrow", "api", "view", "get", api("trials/{trial}/angles/?format=arrow")),
    Try("API angles Parquet", "api", "view", "get", api("trials/{trial}/angles/?format=parquet")),
    Try("API summary", "api", "view", "get", api("trials/{trial}/summary/")),
    Try("API .mot", "api", "view", "get", api("trials/{trial}/mot/")),
    Try("API run", "api", "view", "get", api("runs/{run}/")),
    Try("API run model", "api", "view", "get", api("runs/{run}/model/")),
    Try("API session bundle", "api", "view", "get", api("sessions/{session}/bundle/")),
    Try("API file", "api", "view", "get", api("files/{ref1}/")),
    Try("API lab", "api", "member", "get", api("labs/{lab}/")),
    Try("API session list", "api-list", "view", "get", api("sessions/")),
    Try("API trial list", "api-list", "view", "get", api("trials/")),
    Try("API subject list", "api-list", "view", "get", api("subjects/")),
    # Cohort rows: exactly the rows of the trials the persona reads (here: the one trial or none).
    Try("API summaries", "api-rows", "view", "get", api("summaries/?angle=mcp2_flexion")),
    Try("API summaries CSV", "api-rows", "view", "get", api("summaries/?format=csv")),
    Try("API summaries Parquet", "api-rows", "view", "get", api("summaries/?format=parquet")),
    Try("API aggregate", "api-rows", "view", "get", api(AGGREGATE)),
    Try("API event values", "api-rows", "view", "get", api("event-values/?format=csv")),
    Try("API curves", "api-rows", "view", "get", api("curves/?angle=mcp2_flexion&points=3")),
    Try("API curves Parquet", "api-rows", "view", "get", api("curves/?points=3&format=parquet")),
    Try("API curve aggregate", "api-rows", "view", "get", api(CURVE_AGGREGATE)),
    Try("API trial events", "api", "view", "get", api("trials/{trial}/events/")),
    Try("Explore page", "page-rows", "view", "get", lambda w: reverse("web:explore-counts")),
    # Datasets: lab A's dataset, version 1 holding the session, its files built.
    Try("dataset page", "page", "view", "get", page("web:dataset", "dataset")),
    Try("dataset version page", "page", "view", "get", version_page("web:dataset-version")),
    Try("version status", "page", "view", "get", version_page("web:dataset-version-status")),
    Try("version file", "file", "view", "get", version_page("web:dataset-version-file", FILE)),
    Try("API dataset", "api", "view", "get", api("datasets/{dataset}/")),
    Try("API dataset versions", "api", "view", "get", api("datasets/{dataset}/versions/")),
    Try("API dataset version", "api", "view", "get", api("datasets/{dataset}/versions/1/")),
    Try("API version files", "api", "view", "get", api("datasets/{dataset}/versions/1/files/")),
    Try("API version file", "api", "view", "get", api(VERSION + "files/" + FILE)),
    Try("API version build", "api", "view", "post", api(VERSION + "build/"), {}),
    Try("API dataset list", "api-list", "view", "get", api("datasets/")),
    Try("API version rows", "api-rows", "view", "get", api("summaries/?dataset={version}")),
    Try("freeze page", "page", "publish", "post", page("web:dataset-freeze", "dataset")),
    Try("API freeze", "api", "publish", "post", api("datasets/{dataset}/freeze/"), {}),
    Try("dataset edit page", "page", "publish", "get", page("web:dataset-edit", "dataset")),
    # The dataset's own values sent back: every try leaves the world as it was.
    Try("dataset edit", "page", "publish", "post", page("web:dataset-edit", "dataset"), CITED),
    Try("API dataset edit", "api", "publish", "patch", api("datasets/{dataset}/"), {"title": "A"}),
    Try("API new dataset", "api", "publish-lab", "post", api("datasets/"), NEW_DATASET),
    # API changes
    Try("API edit session", "api", "contribute", "patch", api("sessions/{session}/"), NOTE),
    Try("API edit trial", "api", "contribute", "patch", api("trials/{trial}/"), {"label": "x"}),
    Try("API edit subject", "api", "contribute", "patch", api("subjects/{subject}/"), NOTE),
    Try("API reprocess", "api", "contribute", "post", api("sessions/{session}/reprocess/"), {}),
    Try("API set events", "api", "contribute", "put", api("trials/{trial}/events/"), EVENTS),
    # A visibility the service refuses (422): the permission is decided before the value.
    Try("API visibility", "api", "share", "post", api("sessions/{session}/visibility/"), BOGUS),
    Try("API deletion plan", "api", "delete", "get", api("sessions/{session}/deletion/")),
    Try("API delete subject", "api", "delete", "delete", api("subjects/{subject}/")),
]  # fmt: skip
# Deleting for real comes last, and the manager (the one allowed) acts last.
ORDER = [p for p in PERSONAS if p != "manager"] + ["manager"]


def outcome(try_: Try, response, world) -> str:
    code = response.status_code
    if code >= 500:
        return f"server error {code}"
    if try_.channel.startswith("api") and code == 401:
        return "login"
    if code == 302 and response["Location"].startswith(reverse("web:login")):
        return "login"
    if code == 404:
        return "missing"
    if code == 403:
        return "forbidden"
    if try_.channel == "api-list":
        ids = {row["id"] for row in response.json()["results"]}
        return "allowed" if ids & world["listed"] else "missing"
    if try_.channel.endswith("-rows"):
        trials = rows_of(response)
        if trials is None:  # counts only (the Explore page's)
            count = response.json()["trials"]
            return "allowed" if count == 1 else "missing" if count == 0 else f"{count} trials"
        if trials == {str(world["trial"])}:
            return "allowed"
        return "missing" if not trials else f"rows of other trials: {trials}"
    return "allowed"


def rows_of(response) -> set[str] | None:
    """The trial ids of a cohort response's rows (JSON pages, aggregates, CSV, Parquet)."""
    kind = response["Content-Type"]
    if kind.startswith("application/vnd.apache.parquet"):
        data = b"".join(response.streaming_content)
        return set(pq.read_table(io.BytesIO(data), columns=["trial_id"])["trial_id"].to_pylist())
    if kind.startswith("text/csv"):
        data = b"".join(response.streaming_content)
        return set(pd.read_csv(io.BytesIO(data), usecols=["trial_id"])["trial_id"].astype(str))
    body = response.json()
    if "trials" in body and "results" not in body:
        return None
    rows = body.get("results", body.get("rows", []))
    return {str(row["trial_id"]) for row in rows}


@pytest.fixture
def world(make_user, make_lab, submit, sent):
    users = {name: make_user(name) for name in SIGNED_IN}
    lab_a = make_lab("Lab A", {users[n]: role for n, role in OWNERS.items()})
    lab_b = make_lab("Lab B", {users["shared_lab"]: Role.MANAGER})
    lab_c = make_lab("Lab C", {users["consortium"]: Role.CONTRIBUTOR})
    make_lab("Lab D", {users["outsider"]: Role.MANAGER})
    hands = Consortium.objects.create(name="Hands", slug="hands")
    hands.labs.set([lab_a, lab_c])
    session = submit(users["manager"], lab_a, code="A01")
    process_run.apply(args=[sent[-1]])
    trial = session.trials.get()
    events.set_events(user=users["manager"], trial=trial, events=EVENTS["events"])
    result = trial.results.get()
    dataset = datasets.create_dataset(
        user=users["manager"],
        lab=lab_a,
        data={"title": "A", "description": "B", "authors": [{"name": "C"}], "licence": "CC0-1.0"},
    )
    version = datasets.freeze(user=users["manager"], dataset=dataset)
    assert build_version.apply(args=[version.pk]).get() == "built"
    clients = {}
    for name in PERSONAS:
        web, rest = Client(), APIClient()
        if name != "anonymous":
            web.force_login(users[name])
            _, key = tokens.create_token(user=users[name], name="matrix")
            rest.credentials(HTTP_AUTHORIZATION=f"Token {key}")
        clients[name] = {"web": web, "api": rest}
    return {
        "users": users,
        "clients": clients,
        "lab_b": lab_b,
        "consortium_obj": hands,
        "session_obj": session,
        "lab": lab_a.public_id,
        "session": session.public_id,
        "subject": session.subject.public_id,
        "trial": trial.public_id,
        "result": result.public_id,
        "run": session.runs.get().public_id,
        "ref1": session.ref1.public_id,
        "mot": result.mot.public_id,
        "dataset": dataset.public_id,
        "version": version.public_id,
        "listed": {
            str(session.public_id),
            str(trial.public_id),
            str(session.subject.public_id),
            str(dataset.public_id),
        },
    }


def set_visibility(world, visibility: str) -> None:
    session, manager = world["session_obj"], world["users"]["manager"]
    tomorrow = timezone.localdate() + dt.timedelta(days=1)

    def share(v, **kw):
        sharing.set_visibility(user=manager, session=session, visibility=v, **kw)

    if visibility == "shared with lab B":
        share(Visibility.LABS, shared_with=[world["lab_b"]])
    elif visibility == "consortium":
        share(Visibility.CONSORTIUM, consortium=world["consortium_obj"])
    elif visibility == "public":
        share(Visibility.PUBLIC)
    elif visibility.startswith("embargo to the public"):
        share(Visibility.PRIVATE, embargo_until=tomorrow, release_to=Release.PUBLIC)
    elif visibility.startswith("shared with lab B, embargo"):
        share(
            Visibility.LABS,
            shared_with=[world["lab_b"]],
            consortium=world["consortium_obj"],
            embargo_until=tomorrow,
            release_to=Release.CONSORTIUM,
        )
    if visibility.endswith("ended"):  # the embargo date comes
        Session.objects.filter(pk=session.pk).update(embargo_until=timezone.localdate())


def send(world, persona: str, try_: Try, ids: dict | None = None):
    url = try_.url(ids or world)
    client = world["clients"][persona]["api" if try_.channel.startswith("api") else "web"]
    kwargs = {"format": "json"} if try_.channel.startswith("api") and try_.data is not None else {}
    data = try_.data or {}
    if data.get("lab") == "{lab}":
        data = {**data, "lab": str((ids or world)["lab"])}
    return getattr(client, try_.method)(url, data, **kwargs)


@pytest.mark.parametrize("visibility", list(READERS))
def test_every_user_gets_what_the_sessions_visibility_and_their_role_allow(world, visibility):
    set_visibility(world, visibility)
    wrong = []
    for persona in ORDER:
        for try_ in TRIES:
            want = expected(persona, visibility, try_.need)
            got = outcome(try_, send(world, persona, try_), world)
            if got != want:
                wrong.append(f"{persona} / {try_.name}: expected {want}, got {got}")
    assert not wrong, "\n".join(wrong)


def test_made_up_ids_are_missing_for_everybody(world):
    set_visibility(world, "public")
    made_up = {
        k: uuid.uuid4()
        for k in ("lab", "session", "subject", "trial", "result", "run", "dataset", "version")
    }
    made_up |= {"ref1": uuid.uuid4(), "mot": uuid.uuid4()}
    wrong = []
    for persona in ORDER:
        for try_ in TRIES:
            if try_.channel == "api-list" or try_.channel.endswith("-rows"):
                continue
            want = "login" if persona == "anonymous" else "missing"
            got = outcome(try_, send(world, persona, try_, made_up), world)
            if got != want:
                wrong.append(f"{persona} / {try_.name}: expected {want}, got {got}")
    assert not wrong, "\n".join(wrong)


def test_downloads_by_other_labs_readers_are_in_the_owning_labs_log(world):
    set_visibility(world, "shared with lab B")
    for try_ in TRIES:
        if try_.name in ("download Ref1", "API angles CSV", "API session bundle"):
            send(world, "shared_lab", try_)
    events = AuditEvent.objects.filter(actor=world["users"]["shared_lab"])
    assert set(events.values_list("action", flat=True)) == {
        AuditAction.FILE_DOWNLOADED,
        AuditAction.ANGLES_EXPORTED,
        AuditAction.BUNDLE_DOWNLOADED,
    }
    assert {e.lab.name for e in events} == {"Lab A"}


def test_only_the_owning_labs_members_learn_which_labs_a_session_is_shared_with(world, make_lab):
    lab_e = make_lab("Lab E")
    sharing.set_visibility(
        user=world["users"]["manager"],
        session=world["session_obj"],
        visibility=Visibility.LABS,
        shared_with=[world["lab_b"], lab_e],
    )
    session_page = next(t for t in TRIES if t.name == "session page")
    api_session = next(t for t in TRIES if t.name == "API session")
    wrong, readers = [], set()
    for persona in SIGNED_IN:
        page_answer = send(world, persona, session_page)
        if page_answer.status_code == 404:
            continue
        readers.add(persona)
        told = {
            "page": "Lab E" in page_answer.content.decode(),
            "API": send(world, persona, api_session).json()["sharing"]["shared_with"] is not None,
        }
        for channel, was_told in told.items():
            if was_told != (persona in OWNERS):
                wrong.append(f"{persona} / {channel}: told the labs: {was_told}")
    assert readers == {*OWNERS, "shared_lab"}
    assert not wrong, "\n".join(wrong)
