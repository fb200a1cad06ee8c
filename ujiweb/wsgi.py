"""WSGI entry point (gunicorn ujiweb.wsgi)."""

import os

from django.core.wsgi import get_wsgi_application

os.environ.setdefault("DJANGO_SETTINGS_MODULE", "ujiweb.settings")

application = get_wsgi_application()
