from django.urls import path

from ujiweb.processing import views

app_name = "files"

urlpatterns = [
    path("<uuid:file_id>/", views.download_file, name="download"),
    path("runs/<uuid:run_id>/bundle.zip", views.download_run_bundle, name="run-bundle"),
    path("sessions/<uuid:session_id>/bundle.zip", views.download_session_bundle, name="bundle"),
]
