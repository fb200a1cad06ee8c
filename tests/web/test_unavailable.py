"""While the database cannot be reached, the API and the pages answer 503 with Retry-After,
and the bulk client waits as asked instead of giving up."""

from __future__ import annotations

import os
import threading

import pytest
import requests
from django.conf import settings

from ujiweb.api import services as tokens

from .conftest import test_database_url
from .faults import TcpProxy, WebServer, client_module

pytestmark = [pytest.mark.integration, pytest.mark.django_db(transaction=True)]


@pytest.fixture
def proxied_web(transactional_db, tmp_path, media_root):
    """gunicorn reaching the test database through a proxy the test can cut."""
    direct = test_database_url()
    host_port = direct.split("@", 1)[1].split("/", 1)[0]
    host, port = host_port.rsplit(":", 1)
    proxy = TcpProxy((host, int(port)))
    env = {
        **os.environ,
        "DATABASE_URL": direct.replace(f"@{host_port}/", f"@127.0.0.1:{proxy.port}/"),
        "UJIWEB_MEDIA_ROOT": str(media_root),
        "UJIWEB_VAR_DIR": str(tmp_path),
        "DJANGO_ALLOWED_HOSTS": "127.0.0.1",
        "UJIWEB_RETRY_AFTER_SECONDS": "1",
    }
    web = WebServer(env, tmp_path / "web.log").start()
    try:
        yield web, proxy
    finally:
        web.stop()
        proxy.close()


def test_the_api_answers_503_with_retry_after_while_the_database_is_down(proxied_web, user):
    web, proxy = proxied_web
    _, key = tokens.create_token(user=user, name="outage")
    headers = {"Authorization": f"Token {key}"}
    assert requests.get(web.url + "/api/v1/runs/", headers=headers, timeout=30).status_code == 200

    proxy.cut()
    response = requests.get(web.url + "/api/v1/runs/", headers=headers, timeout=30)

    assert response.status_code == 503
    assert response.headers["Retry-After"] == "1"
    assert response.json()["detail"].startswith("The database cannot be reached")


def test_a_page_answers_503_with_retry_after_while_the_database_is_down(proxied_web, user, client):
    web, proxy = proxied_web
    client.force_login(user)  # a session row, read by the page once the database is gone
    cookie = {settings.SESSION_COOKIE_NAME: client.cookies[settings.SESSION_COOKIE_NAME].value}
    assert requests.get(web.url + "/", cookies=cookie, timeout=30).status_code == 200

    proxy.cut()
    response = requests.get(web.url + "/", cookies=cookie, timeout=30)

    assert response.status_code == 503 and response.headers["Retry-After"] == "1"
    assert "The database cannot be reached" in response.text


def test_the_bulk_client_waits_as_asked_and_gets_its_answer_once_the_database_is_back(
    proxied_web, user
):
    web, proxy = proxied_web
    _, key = tokens.create_token(user=user, name="outage")
    api = client_module().Api(web.url, key, retries=10)
    proxy.cut()
    threading.Timer(2.0, proxy.restore).start()

    rows = api.get("runs/")  # answered 503 until the timer restores the database

    assert rows["results"] == []


def test_the_client_reads_retry_after_in_seconds_or_as_a_date_and_caps_it():
    client = client_module()

    def answer(status: int, value: str | None) -> requests.Response:
        response = requests.Response()
        response.status_code = status
        if value is not None:
            response.headers["Retry-After"] = value
        return response

    assert client.retry_after(answer(503, "7")) == 7.0
    assert client.retry_after(answer(503, "100000")) == client.MAX_RETRY_AFTER
    assert client.retry_after(answer(503, "Wed, 21 Oct 2015 07:28:00 GMT")) == 0.0
    assert client.retry_after(answer(503, None)) is None
    assert client.retry_after(answer(500, "7")) is None
