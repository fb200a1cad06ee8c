from django.urls import path

from ujiweb.processing import views

app_name = "files"

urlpatterns = [
    path("<uuid:file_id>/", views.download_file, name="download"),
    path("runs/<uuid:run_id>/bundle.zip", views.download_bundle, name="bundle"),
]
