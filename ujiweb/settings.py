"""Settings of the ujiweb project, read from the environment.

Every value has a default that runs the application on one machine with nothing installed:
SQLite under ``var/``, a Celery broker on a SQLite file, uploads under ``var/media``. Production
sets ``DATABASE_URL``, ``CELERY_BROKER_URL``, ``DJANGO_SECRET_KEY``, ``DJANGO_ALLOWED_HOSTS``
and, for S3-compatible storage, ``STORAGE_BACKEND=s3`` with the ``AWS_*`` variables.
``.env.example`` lists each variable. A malformed value stops the process at start-up with a
message naming the variable, instead of being read as some default.
"""

from __future__ import annotations

import importlib.util
import os
import secrets
from pathlib import Path

import dj_database_url
from django.core.exceptions import ImproperlyConfigured

BASE_DIR = Path(__file__).resolve().parent.parent

_TRUE = {"1", "true", "yes", "on"}
_FALSE = {"0", "false", "no", "off", ""}


def env_str(name: str, default: str) -> str:
    return os.environ.get(name, default)


def env_bool(name: str, default: bool) -> bool:
    raw = os.environ.get(name)
    if raw is None:
        return default
    value = raw.strip().lower()
    if value in _TRUE:
        return True
    if value in _FALSE:
        return False
    raise ImproperlyConfigured(
        f"{name} must be one of 1/0, true/false, yes/no, on/off; got {raw!r}"
    )


def env_int(name: str, default: int, *, minimum: int | None = None) -> int:
    raw = os.environ.get(name)
    if raw is None or raw.strip() == "":
        return default
    try:
        value = int(raw)
    except ValueError:
        raise ImproperlyConfigured(f"{name} must be an integer; got {raw!r}") from None
    if minimum is not None and value < minimum:
        raise ImproperlyConfigured(f"{name} must be at least {minimum}; got {value}")
    return value


def env_float(name: str, default: float, *, minimum: float | None = None) -> float:
    raw = os.environ.get(name)
    if raw is None or raw.strip() == "":
        return default
    try:
        value = float(raw)
    except ValueError:
        raise ImproperlyConfigured(f"{name} must be a number; got {raw!r}") from None
    if minimum is not None and value < minimum:
        raise ImproperlyConfigured(f"{name} must be at least {minimum}; got {value}")
    return value


def env_list(name: str, default: list[str]) -> list[str]:
    raw = os.environ.get(name)
    if raw is None:
        return default
    return [item.strip() for item in raw.split(",") if item.strip()]


def env_choice(name: str, default: str, choices: tuple[str, ...]) -> str:
    value = os.environ.get(name, default).strip().lower()
    if value not in choices:
        raise ImproperlyConfigured(f"{name} must be one of {', '.join(choices)}; got {value!r}")
    return value


VAR_DIR = Path(env_str("UJIWEB_VAR_DIR", str(BASE_DIR / "var")))
VAR_DIR.mkdir(parents=True, exist_ok=True)


def _secret_key() -> str:
    """The key from the environment, else one generated once and kept in ``var/``.

    A generated key is fine for one machine; web and workers on several machines must share
    ``DJANGO_SECRET_KEY``.
    """
    key = os.environ.get("DJANGO_SECRET_KEY")
    if key is not None:
        if len(key) < 32:
            raise ImproperlyConfigured("DJANGO_SECRET_KEY must be at least 32 characters long")
        return key
    path = VAR_DIR / "secret_key"
    if not path.exists():
        path.write_text(secrets.token_urlsafe(50))
        path.chmod(0o600)
    return path.read_text().strip()


# --- Core ---------------------------------------------------------------------------------

DEBUG = env_bool("DJANGO_DEBUG", False)
SECRET_KEY = _secret_key()
ALLOWED_HOSTS = env_list("DJANGO_ALLOWED_HOSTS", ["localhost", "127.0.0.1", "[::1]"])
CSRF_TRUSTED_ORIGINS = env_list("DJANGO_CSRF_TRUSTED_ORIGINS", [])

INSTALLED_APPS = [
    "django.contrib.admin",
    "django.contrib.auth",
    "django.contrib.contenttypes",
    "django.contrib.sessions",
    "django.contrib.messages",
    "whitenoise.runserver_nostatic",
    "django.contrib.staticfiles",
    "rest_framework",
    "drf_spectacular",
    "drf_spectacular_sidecar",
    "ujiweb.labs",
    "ujiweb.sharing",
    "ujiweb.studies",
    "ujiweb.processing",
    "ujiweb.events",
    "ujiweb.audit",
    "ujiweb.datasets",
    "ujiweb.api",
]
# The pages app; guarded only while it is being written alongside this one.
if importlib.util.find_spec("ujiweb.web") is not None:
    INSTALLED_APPS.append("ujiweb.web")

MIDDLEWARE = [
    # First: a request over the size limit is refused before anything reads its body.
    "ujiweb.uploads.RequestSizeMiddleware",
    "django.middleware.security.SecurityMiddleware",
    "ujiweb.headers.SecurityHeadersMiddleware",
    "whitenoise.middleware.WhiteNoiseMiddleware",
    "django.contrib.sessions.middleware.SessionMiddleware",
    "django.middleware.common.CommonMiddleware",
    "django.middleware.csrf.CsrfViewMiddleware",
    "django.contrib.auth.middleware.AuthenticationMiddleware",
    "ujiweb.access.middleware.PolicyMemoryMiddleware",
    "django.contrib.messages.middleware.MessageMiddleware",
    "ujiweb.signin.LockoutStatusMiddleware",
    "django.middleware.clickjacking.XFrameOptionsMiddleware",
    # Last, so that it sees the exceptions of the views first.
    "ujiweb.unavailable.DatabaseUnavailableMiddleware",
]

ROOT_URLCONF = "ujiweb.urls"
WSGI_APPLICATION = "ujiweb.wsgi.application"

TEMPLATES = [
    {
        "BACKEND": "django.template.backends.django.DjangoTemplates",
        "DIRS": [BASE_DIR / "templates"],
        "APP_DIRS": True,
        "OPTIONS": {
            "context_processors": [
                "django.template.context_processors.request",
                "django.contrib.auth.context_processors.auth",
                "django.contrib.messages.context_processors.messages",
            ],
        },
    },
]

LOGIN_URL = env_str("DJANGO_LOGIN_URL", "/accounts/login/")
LOGIN_REDIRECT_URL = "/"
LOGOUT_REDIRECT_URL = "/"

# --- Database -----------------------------------------------------------------------------

_DEFAULT_DATABASE_URL = f"sqlite:///{VAR_DIR / 'ujiweb.sqlite3'}"
DATABASES = {
    "default": dj_database_url.parse(
        env_str("DATABASE_URL", _DEFAULT_DATABASE_URL),
        conn_max_age=env_int("DATABASE_CONN_MAX_AGE", 0, minimum=0),
        conn_health_checks=True,
    )
}
if DATABASES["default"]["ENGINE"] == "django.db.backends.sqlite3":
    # The web process and the worker write the same file: WAL lets readers go on while one
    # writes, and IMMEDIATE transactions take the write lock up front instead of failing with
    # "database is locked" on upgrade. https://docs.djangoproject.com/en/5.2/ref/databases/#sqlite-notes
    DATABASES["default"]["OPTIONS"] = {
        "init_command": "PRAGMA journal_mode=WAL; PRAGMA synchronous=NORMAL;",
        "transaction_mode": "IMMEDIATE",
        "timeout": 20,
    }

DEFAULT_AUTO_FIELD = "django.db.models.BigAutoField"

AUTH_PASSWORD_VALIDATORS = [
    {"NAME": "django.contrib.auth.password_validation.UserAttributeSimilarityValidator"},
    {"NAME": "django.contrib.auth.password_validation.MinimumLengthValidator"},
    {"NAME": "django.contrib.auth.password_validation.CommonPasswordValidator"},
    {"NAME": "django.contrib.auth.password_validation.NumericPasswordValidator"},
]

LANGUAGE_CODE = "en-us"
TIME_ZONE = env_str("DJANGO_TIME_ZONE", "UTC")
USE_I18N = True
USE_TZ = True

# --- Cache --------------------------------------------------------------------------------
# Each web process keeps in memory what never changes once stored: runs' QC reports and the
# session page's fragments drawn from a result (keyed by its id). Nothing that a permission
# or a run's progress decides is cached. https://docs.djangoproject.com/en/5.2/topics/cache/

# "envelopes": the trial page's min-max envelope pyramid of each result, built once per
# result and kept under the result's id (a re-run makes a new result, so nothing is ever
# stale). About 30 MB for a ten-minute trial at 100 Hz, so it has a cache of its own with
# few entries: each web process keeps the newest UJIWEB_ENVELOPE_CACHE_ENTRIES in memory;
# with UJIWEB_ENVELOPE_CACHE_URL (redis://...) the processes share one Redis cache instead.
UJIWEB_ENVELOPE_CACHE_ENTRIES = env_int("UJIWEB_ENVELOPE_CACHE_ENTRIES", 8, minimum=1)
_envelope_cache_url = env_str("UJIWEB_ENVELOPE_CACHE_URL", "")

CACHES = {
    "default": {
        "BACKEND": "django.core.cache.backends.locmem.LocMemCache",
        "TIMEOUT": env_int("UJIWEB_CACHE_SECONDS", 3600, minimum=0),
        "OPTIONS": {"MAX_ENTRIES": env_int("UJIWEB_CACHE_ENTRIES", 2000, minimum=1)},
    },
    "envelopes": (
        {
            "BACKEND": "django.core.cache.backends.redis.RedisCache",
            "LOCATION": _envelope_cache_url,
            "TIMEOUT": 7 * 24 * 3600,
        }
        if _envelope_cache_url
        else {
            "BACKEND": "django.core.cache.backends.locmem.LocMemCache",
            "LOCATION": "envelopes",
            "TIMEOUT": None,
            "OPTIONS": {"MAX_ENTRIES": UJIWEB_ENVELOPE_CACHE_ENTRIES},
        }
    ),
}

# --- Files --------------------------------------------------------------------------------

STATIC_URL = "/static/"
STATIC_ROOT = Path(env_str("DJANGO_STATIC_ROOT", str(VAR_DIR / "static")))
if STATIC_ROOT.is_relative_to(VAR_DIR):
    STATIC_ROOT.mkdir(exist_ok=True)  # whitenoise warns about a missing one on every start
STATICFILES_DIRS = [p for p in (BASE_DIR / "static",) if p.is_dir()]

MEDIA_URL = "/media/"  # never served directly: every file goes through an access check
MEDIA_ROOT = Path(env_str("UJIWEB_MEDIA_ROOT", str(VAR_DIR / "media")))

STORAGE_BACKEND = env_choice("STORAGE_BACKEND", "local", ("local", "s3"))
if STORAGE_BACKEND == "s3":
    # https://django-storages.readthedocs.io/en/latest/backends/amazon-S3.html
    _s3_options = {
        "bucket_name": os.environ.get("AWS_STORAGE_BUCKET_NAME") or "",
        "endpoint_url": os.environ.get("AWS_S3_ENDPOINT_URL") or None,
        "region_name": os.environ.get("AWS_S3_REGION_NAME") or None,
        "access_key": os.environ.get("AWS_ACCESS_KEY_ID") or None,
        "secret_key": os.environ.get("AWS_SECRET_ACCESS_KEY") or None,
        "location": env_str("AWS_LOCATION", ""),
        "default_acl": None,
        "querystring_auth": True,
        "file_overwrite": False,
    }
    if not _s3_options["bucket_name"]:
        raise ImproperlyConfigured("STORAGE_BACKEND=s3 needs AWS_STORAGE_BUCKET_NAME")
    _default_storage = {"BACKEND": "storages.backends.s3.S3Storage", "OPTIONS": _s3_options}
else:
    _default_storage = {"BACKEND": "django.core.files.storage.FileSystemStorage"}

STORAGES = {
    "default": _default_storage,
    # Hashed, compressed names need collectstatic first: the image build does it and sets
    # UJIWEB_STATIC_MANIFEST=1; runserver and the tests serve the files by their plain names.
    "staticfiles": {
        "BACKEND": (
            "whitenoise.storage.CompressedManifestStaticFilesStorage"
            if env_bool("UJIWEB_STATIC_MANIFEST", False)
            else "django.contrib.staticfiles.storage.StaticFilesStorage"
        )
    },
}
# Whitenoise finds files through the finders when they were never collected (runserver,
# tests); production runs collectstatic in the image.
WHITENOISE_USE_FINDERS = env_bool("WHITENOISE_USE_FINDERS", True)
WHITENOISE_MANIFEST_STRICT = False

# Uploads: Ref1, Ref2 and tasks arrive in one form; a 60-s Vicon CSV is a few MB, a
# 10-minute one about 46 MB. Limits per file, per request (every file of it with the form's
# fields, from its Content-Length) and on the number of files (ujiweb/uploads.py).
DATA_UPLOAD_MAX_NUMBER_FILES = env_int("UJIWEB_MAX_UPLOAD_FILES", 200, minimum=3)
UJIWEB_MAX_UPLOAD_BYTES = env_int("UJIWEB_MAX_UPLOAD_BYTES", 200 * 1024 * 1024, minimum=1)
UJIWEB_MAX_REQUEST_BYTES = env_int("UJIWEB_MAX_REQUEST_BYTES", 1024 * 1024 * 1024, minimum=1)
# Small requests are parsed in memory; larger ones go to temporary files, hashed as they
# arrive and linked (not copied) into the upload check's staging folder.
FILE_UPLOAD_HANDLERS = [
    "django.core.files.uploadhandler.MemoryFileUploadHandler",
    "ujiweb.uploads.StagingUploadHandler",
]

# --- Celery -------------------------------------------------------------------------------
# https://docs.celeryq.dev/en/stable/userguide/configuration.html

# The embedded default: a SQLite file through kombu's SQLAlchemy transport, polled every
# 0.25 s (ujiweb.broker; a URL given in CELERY_BROKER_URL uses its own scheme's transport).
_DEFAULT_BROKER_URL = f"sqlite:///{VAR_DIR / 'celery-broker.sqlite3'}"
CELERY_BROKER_URL = env_str("CELERY_BROKER_URL", _DEFAULT_BROKER_URL)
if CELERY_BROKER_URL == _DEFAULT_BROKER_URL:
    CELERY_BROKER_TRANSPORT = "ujiweb.broker:Transport"
# Run state lives in our own tables (ProcessingRun), so no result backend.
CELERY_TASK_IGNORE_RESULT = True
CELERY_RESULT_BACKEND = None
# One queue for processing runs; the tests give every test run its own.
UJIWEB_PROCESSING_QUEUE = env_str("UJIWEB_PROCESSING_QUEUE", "ujiweb-processing")
CELERY_TASK_DEFAULT_QUEUE = UJIWEB_PROCESSING_QUEUE
# Acknowledge after the task returns, so a message whose worker dies is delivered again...
# https://docs.celeryq.dev/en/stable/userguide/configuration.html#task-acks-late
CELERY_TASK_ACKS_LATE = True
# ...including when the pool process is killed (OOM, SIGKILL): reject and requeue it.
# https://docs.celeryq.dev/en/stable/userguide/configuration.html#task-reject-on-worker-lost
CELERY_TASK_REJECT_ON_WORKER_LOST = True
# A run takes seconds to minutes: take one message at a time so another worker gets the next.
# https://docs.celeryq.dev/en/stable/userguide/optimizing.html#prefetch-limits
CELERY_WORKER_PREFETCH_MULTIPLIER = 1
CELERY_BROKER_CONNECTION_RETRY_ON_STARTUP = True
CELERY_TASK_SERIALIZER = "json"
CELERY_ACCEPT_CONTENT = ["json"]
CELERY_WORKER_HIJACK_ROOT_LOGGER = False
# When the broker connection is lost, let running runs go on (Celery 5's default, which
# Celery 6 turns to True, cancelling them). A run's ownership is its claim and lease in the
# database, not the broker message: it records its results once, and the redelivered
# message finds the run done. Cancelling would throw away minutes of work at every broker
# restart and compute the run again.
# https://docs.celeryq.dev/en/stable/userguide/configuration.html#worker-cancel-long-running-tasks-on-connection-loss
CELERY_WORKER_CANCEL_LONG_RUNNING_TASKS_ON_CONNECTION_LOSS = False
CELERY_BROKER_TRANSPORT_OPTIONS: dict[str, object] = {}
if CELERY_BROKER_URL.startswith(("redis://", "rediss://")):
    # Redis redelivers an unacknowledged message (its worker machine vanished) after this
    # many seconds; it must exceed the longest run.
    # https://docs.celeryq.dev/en/stable/getting-started/backends-and-brokers/redis.html#visibility-timeout
    CELERY_BROKER_TRANSPORT_OPTIONS["visibility_timeout"] = env_int(
        "CELERY_VISIBILITY_TIMEOUT", 3600, minimum=1
    )
    # How often a worker looks for such messages; kombu's default is about every 100 s
    # (a sweep every 10 s, scanning on every 10th). Set to scan every N seconds.
    _restore_every = env_int("CELERY_UNACKED_RESTORE_SECONDS", 0, minimum=0)
    if _restore_every:
        CELERY_BROKER_TRANSPORT_OPTIONS["unacked_restore_interval"] = _restore_every
        CELERY_BROKER_TRANSPORT_OPTIONS["unacked_restore_throttle"] = 1

# --- Processing runs ------------------------------------------------------------------------

# A worker renews its lease on a running run every third of this; a run whose lease has
# expired belongs to a dead worker and may be claimed again by a redelivered message.
UJIWEB_RUN_LEASE_SECONDS = env_float("UJIWEB_RUN_LEASE_SECONDS", 60.0, minimum=1.0)
# Bounded retries of transient failures (database or storage unreachable).
UJIWEB_RUN_MAX_RETRIES = env_int("UJIWEB_RUN_MAX_RETRIES", 3, minimum=0)
UJIWEB_RUN_RETRY_DELAY_SECONDS = env_float("UJIWEB_RUN_RETRY_DELAY_SECONDS", 10.0, minimum=0.0)
# Workers lost (killed, out of memory, past the hard time limit) before a run is given up.
UJIWEB_RUN_MAX_ATTEMPTS = env_int("UJIWEB_RUN_MAX_ATTEMPTS", 3, minimum=1)
# How many times a delivery waits for another worker's live lease before giving up.
UJIWEB_RUN_MAX_WAITS = env_int("UJIWEB_RUN_MAX_WAITS", 30, minimum=0)
# Every worker sweeps this often for runs whose task must be sent again (processing.sweep):
# never published (the broker was down), or running with an expired lease (worker killed).
UJIWEB_RUN_SWEEP_SECONDS = env_float("UJIWEB_RUN_SWEEP_SECONDS", 15.0, minimum=0.1)
# A queued run whose task the broker accepted this long ago is published again, in case the
# broker lost it; a second delivery is harmless, so this only bounds the wait.
UJIWEB_RUN_REQUEUE_SECONDS = env_float("UJIWEB_RUN_REQUEUE_SECONDS", 600.0, minimum=1.0)
# Time limits of a run (processing.limits): soft = base + per MB of input; hard = soft + grace.
UJIWEB_RUN_TIME_LIMIT_BASE_SECONDS = env_float(
    "UJIWEB_RUN_TIME_LIMIT_BASE_SECONDS", 300.0, minimum=1.0
)
UJIWEB_RUN_TIME_LIMIT_SECONDS_PER_MB = env_float(
    "UJIWEB_RUN_TIME_LIMIT_SECONDS_PER_MB", 10.0, minimum=0.0
)
UJIWEB_RUN_TIME_LIMIT_GRACE_SECONDS = env_float(
    "UJIWEB_RUN_TIME_LIMIT_GRACE_SECONDS", 60.0, minimum=1.0
)

# Seconds a client is asked to wait (Retry-After of a 503) while the database is unreachable.
UJIWEB_RETRY_AFTER_SECONDS = env_int("UJIWEB_RETRY_AFTER_SECONDS", 10, minimum=1)

# --- Cache "lockout": the sign-in lockout's counts (ujiweb/lockout.py) ----------------------
# Unlike the per-process "default" cache, every web process must see the same counts: Redis
# when the broker is Redis (or UJIWEB_LOCKOUT_CACHE_URL), else the process's memory (one
# process, as ./scripts/run runs). An empty value means the default, as in .env.example.
# https://docs.djangoproject.com/en/5.2/topics/cache/#redis
UJIWEB_LOCKOUT_CACHE_URL = env_str("UJIWEB_LOCKOUT_CACHE_URL", "") or (
    CELERY_BROKER_URL if CELERY_BROKER_URL.startswith(("redis://", "rediss://")) else ""
)
if UJIWEB_LOCKOUT_CACHE_URL:
    CACHES["lockout"] = {
        "BACKEND": "django.core.cache.backends.redis.RedisCache",
        "LOCATION": UJIWEB_LOCKOUT_CACHE_URL,
        "KEY_PREFIX": env_str("UJIWEB_LOCKOUT_CACHE_KEY_PREFIX", "ujiweb"),
    }
else:
    CACHES["lockout"] = {
        "BACKEND": "django.core.cache.backends.locmem.LocMemCache",
        "LOCATION": "lockout",
    }

# --- Sign-in lockout (ujiweb/lockout.py) ----------------------------------------------------
# Failures allowed before the first lockout, per account and per client address; then each
# failure locks for DELAY x 2^(n-1) seconds (n = failures past the free ones), at most MAX.
UJIWEB_LOGIN_FREE_FAILURES = env_int("UJIWEB_LOGIN_FREE_FAILURES", 5, minimum=0)
UJIWEB_LOGIN_FREE_FAILURES_PER_ADDRESS = env_int(
    "UJIWEB_LOGIN_FREE_FAILURES_PER_ADDRESS", 20, minimum=0
)
UJIWEB_LOGIN_DELAY_SECONDS = env_float("UJIWEB_LOGIN_DELAY_SECONDS", 2.0, minimum=0.001)
UJIWEB_LOGIN_MAX_DELAY_SECONDS = env_float("UJIWEB_LOGIN_MAX_DELAY_SECONDS", 3600.0, minimum=1.0)
# Failures are forgotten this long after the last one.
UJIWEB_LOGIN_FORGET_SECONDS = env_int("UJIWEB_LOGIN_FORGET_SECONDS", 86400, minimum=60)
# The request header holding the client's address, set by a trusted proxy in front (nginx:
# X-Real-IP -> "HTTP_X_REAL_IP"); empty: REMOTE_ADDR. Never set it without such a proxy: a
# client could then name any address.
UJIWEB_CLIENT_IP_HEADER = env_str("UJIWEB_CLIENT_IP_HEADER", "")

# --- Security behind a proxy (production) -------------------------------------------------

if env_bool("DJANGO_SECURE_PROXY_SSL", False):
    SECURE_PROXY_SSL_HEADER = ("HTTP_X_FORWARDED_PROTO", "https")
    SESSION_COOKIE_SECURE = True
    CSRF_COOKIE_SECURE = True
    SECURE_SSL_REDIRECT = True
    # Start small: browsers remember HSTS, a mistake locks users out for that long.
    SECURE_HSTS_SECONDS = env_int("DJANGO_HSTS_SECONDS", 0, minimum=0)

# --- REST framework: /api/v1/ -------------------------------------------------------------
# https://www.django-rest-framework.org/api-guide/settings/

REST_FRAMEWORK = {
    # Personal tokens for scripts; the browser's login works too (with its CSRF check).
    "DEFAULT_AUTHENTICATION_CLASSES": [
        "ujiweb.api.authentication.TokenAuthentication",
        "rest_framework.authentication.SessionAuthentication",
    ],
    "DEFAULT_PERMISSION_CLASSES": ["rest_framework.permissions.IsAuthenticated"],
    "DEFAULT_RENDERER_CLASSES": ["rest_framework.renderers.JSONRenderer"],
    "DEFAULT_PARSER_CLASSES": [
        "ujiweb.api.parsers.JSONParser",
        "rest_framework.parsers.MultiPartParser",
    ],
    "DEFAULT_PAGINATION_CLASS": "ujiweb.api.pagination.Pagination",
    "EXCEPTION_HANDLER": "ujiweb.api.errors.exception_handler",
    "DEFAULT_SCHEMA_CLASS": "ujiweb.api.schema.AutoSchema",
    "UNAUTHENTICATED_USER": "django.contrib.auth.models.AnonymousUser",
}

# https://drf-spectacular.readthedocs.io/en/latest/settings.html
SPECTACULAR_SETTINGS = {
    "TITLE": "UJI-Hand API",
    "DESCRIPTION": (
        "Labs, subjects, sessions, trials, processing runs and results of the UJI-Hand "
        "database. Authenticate with a personal token (`Authorization: Token uji_...`, from "
        "the API tokens page) or the browser's login. Errors are JSON: "
        '`{"detail": "...", "problems": [{"field", "file", "message"}]}`.'
    ),
    "VERSION": "1",
    "SERVE_INCLUDE_SCHEMA": False,
    "SCHEMA_PATH_PREFIX": "/api/v1",
    # Separate request and response components, so uploads appear as files.
    "COMPONENT_SPLIT_REQUEST": True,
    "ENUM_NAME_OVERRIDES": {
        "VisibilityEnum": "ujiweb.studies.models.Visibility",
        "RunStatusEnum": "ujiweb.processing.models.RunStatus",
    },
    # Swagger UI and Redoc from drf-spectacular-sidecar, served from static (no CDN).
    "SWAGGER_UI_DIST": "SIDECAR",
    "SWAGGER_UI_FAVICON_HREF": "SIDECAR",
    "REDOC_DIST": "SIDECAR",
}

LOGGING = {
    "version": 1,
    "disable_existing_loggers": False,
    "formatters": {"plain": {"format": "%(asctime)s %(levelname)s %(name)s: %(message)s"}},
    "handlers": {"console": {"class": "logging.StreamHandler", "formatter": "plain"}},
    "root": {"handlers": ["console"], "level": env_str("DJANGO_LOG_LEVEL", "INFO").upper()},
}
