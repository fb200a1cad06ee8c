# The ujiweb image: the same image runs the web process (gunicorn), the workers (celery) and
# the migrations; docker-compose.yml picks the command.
FROM python:3.11-slim

ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1

WORKDIR /app
RUN useradd --create-home --uid 1000 ujiweb \
    && mkdir -p /app/var /data/media \
    && chown -R ujiweb:ujiweb /app/var /data/media

COPY pyproject.toml README.md manage.py ./
COPY kinematics ./kinematics
COPY ujiweb ./ujiweb
COPY templates ./templates
COPY static ./static
# Editable, so that the project root (templates/, static/) stays next to the code.
RUN pip install -e '.[web]'

# The kinematics kernels are compiled by numba on first use and cached on disk: compile them
# here, once, into a folder the application user may read and extend.
ENV NUMBA_CACHE_DIR=/app/var/numba
RUN python -c "from kinematics.warmup import compile_kernels; compile_kernels()" \
    && chown -R ujiweb:ujiweb /app/var/numba

ARG GIT_COMMIT=""
ENV UJIWEB_GIT_COMMIT=${GIT_COMMIT} \
    UJIWEB_VAR_DIR=/app/var \
    UJIWEB_MEDIA_ROOT=/data/media \
    DJANGO_STATIC_ROOT=/app/staticfiles \
    WHITENOISE_USE_FINDERS=0 \
    UJIWEB_STATIC_MANIFEST=1

# collectstatic needs settings but no secret: a throwaway key for this step only.
RUN DJANGO_SECRET_KEY=collectstatic-only-not-a-real-secret-key-0000 \
    python manage.py collectstatic --noinput

USER ujiweb
EXPOSE 8000
CMD ["gunicorn", "ujiweb.wsgi", "--bind", "0.0.0.0:8000", "--workers", "3", "--access-logfile", "-"]
