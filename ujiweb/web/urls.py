from django.contrib.auth import views as auth
from django.urls import path

from ujiweb.signin import LoginForm
from ujiweb.web.views import (
    dashboard,
    datasets,
    explore,
    labs,
    manage,
    sessions,
    tokens,
    trials,
    upload,
)

app_name = "web"

urlpatterns = [
    path("", dashboard.dashboard, name="dashboard"),
    path("accounts/login/", auth.LoginView.as_view(form_class=LoginForm), name="login"),
    path("accounts/logout/", auth.LogoutView.as_view(), name="logout"),
    path("labs/<uuid:lab_id>/", dashboard.lab_dashboard, name="lab"),
    path("labs/<uuid:lab_id>/members/", labs.lab_members, name="lab-members"),
    path("labs/<uuid:lab_id>/members/invite/", labs.lab_invite, name="lab-invite"),
    path("labs/<uuid:lab_id>/members/role/", labs.lab_member_role, name="lab-member-role"),
    path("labs/<uuid:lab_id>/members/remove/", labs.lab_member_remove, name="lab-member-remove"),
    path("labs/<uuid:lab_id>/activity/", labs.lab_activity, name="lab-activity"),
    path("subjects/<uuid:subject_id>/delete/", manage.subject_delete, name="subject-delete"),
    path("account/tokens/", tokens.tokens, name="tokens"),
    path("account/tokens/<uuid:token_id>/revoke/", tokens.token_revoke, name="token-revoke"),
    path("upload/", upload.upload, name="upload"),
    path("explore/", explore.explore, name="explore"),
    path("explore/counts.json", explore.explore_counts, name="explore-counts"),
    path("datasets/", datasets.dataset_list, name="datasets"),
    path("datasets/new/", datasets.dataset_new, name="dataset-new"),
    path("datasets/<uuid:dataset_id>/", datasets.dataset_detail, name="dataset"),
    path("datasets/<uuid:dataset_id>/edit/", datasets.dataset_edit, name="dataset-edit"),
    path("datasets/<uuid:dataset_id>/freeze/", datasets.dataset_freeze, name="dataset-freeze"),
    path(
        "datasets/<uuid:dataset_id>/v<int:number>/", datasets.version_detail, name="dataset-version"
    ),
    path(
        "datasets/<uuid:dataset_id>/v<int:number>/build/",
        datasets.version_build,
        name="dataset-version-build",
    ),
    path(
        "datasets/<uuid:dataset_id>/v<int:number>/status.json",
        datasets.version_status,
        name="dataset-version-status",
    ),
    path(
        "datasets/<uuid:dataset_id>/v<int:number>/files/<path:path>",
        datasets.version_file,
        name="dataset-version-file",
    ),
    path("sessions/<uuid:session_id>/", sessions.session_detail, name="session"),
    path("sessions/<uuid:session_id>/status.json", sessions.session_status, name="session-status"),
    path("sessions/<uuid:session_id>/rerun/", sessions.session_rerun, name="session-rerun"),
    path("sessions/<uuid:session_id>/tasks/", sessions.session_add_task, name="session-add-task"),
    path(
        "sessions/<uuid:session_id>/replace/",
        sessions.session_replace_file,
        name="session-replace",
    ),
    path("sessions/<uuid:session_id>/sharing/", manage.session_sharing, name="session-sharing"),
    path("sessions/<uuid:session_id>/delete/", manage.session_delete, name="session-delete"),
    path("trials/<uuid:trial_id>/", trials.trial_detail, name="trial"),
    path("trials/<uuid:trial_id>/labels/", trials.trial_edit, name="trial-edit"),
    path(
        "results/<uuid:result_id>/summary.csv",
        trials.trial_summary_csv,
        name="trial-summary-csv",
    ),
    path("results/<uuid:result_id>/angles.bin", trials.trial_angles, name="trial-angles"),
    path("results/<uuid:result_id>/envelope.bin", trials.trial_envelope, name="trial-envelope"),
    path("results/<uuid:result_id>/markers.bin", trials.trial_markers, name="trial-markers"),
    path(
        "results/<uuid:result_id>/normalised.bin",
        trials.trial_normalised,
        name="trial-normalised",
    ),
]
