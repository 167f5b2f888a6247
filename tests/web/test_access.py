"""Who may use the web server: the token on a non-loopback bind, Origin and Host checks."""

from __future__ import annotations

import json
import os
import stat
import urllib.error
import urllib.request
from pathlib import Path

import aiohttp
import pytest
from playwright.sync_api import Browser, Route

from babi.config import WebConfig
from babi.errors import ConfigError
from babi.web.access import is_loopback, load_or_create_token
from tests.conftest import babi
from tests.web.conftest import DESKTOP, PHONE, run_async


def http(url: str, *, method: str = "GET", headers: dict[str, str] | None = None, body: bytes | None = None):
    """(status, JSON or text) of one request, without following redirects."""

    class NoRedirect(urllib.request.HTTPRedirectHandler):
        def redirect_request(self, *args, **kwargs):  # type: ignore[no-untyped-def]
            return None

    request = urllib.request.Request(url, method=method, headers=headers or {}, data=body)
    opener = urllib.request.build_opener(NoRedirect)
    try:
        with opener.open(request, timeout=10) as response:
            status, text, got = response.status, response.read().decode(), dict(response.headers)
    except urllib.error.HTTPError as exc:
        status, text, got = exc.code, exc.read().decode(), dict(exc.headers)
    try:
        return status, json.loads(text), got
    except json.JSONDecodeError:
        return status, text, got


async def ws_status(url: str, headers: dict[str, str] | None = None) -> int:
    """The handshake's HTTP status (101 when the websocket opened)."""
    async with aiohttp.ClientSession() as session:
        try:
            async with session.ws_connect(url, headers=headers or {}) as ws:
                hello = json.loads((await ws.receive(timeout=10)).data)
                assert hello["type"] == "hello"
                return 101
        except aiohttp.WSServerHandshakeError as exc:
            return exc.status


def test_loopback_is_told_apart_from_other_binds() -> None:
    assert all(is_loopback(h) for h in ("127.0.0.1", "127.3.0.1", "::1", "[::1]", "localhost", "LOCALHOST"))
    assert not any(is_loopback(h) for h in ("0.0.0.0", "::", "192.168.1.20", "babi.local", "10.0.0.1"))
    assert is_loopback(WebConfig().host)


@pytest.mark.parametrize(
    ("fields", "message"),
    [
        ({"port": 70000}, "web.port: must be 0..65535, got 70000"),
        ({"host": " "}, "web.host: must not be empty"),
        ({"max_clients": 0}, "web.max_clients: must be 1..10000, got 0"),
        ({"client_queue": 0}, "web.client_queue: must be 1..1000000"),
        ({"body_hz": 500.0}, "web.body_hz: must be <= 100"),
        ({"send_timeout_s": 0.0}, "web.send_timeout_s: must be > 0"),
        ({"allowed_origins": ("http://a.example/",)}, "web.allowed_origins: 'http://a.example/' must look like"),
        ({"port": True}, "web.port: must be a whole number"),
    ],
)
def test_bad_web_settings_name_the_key(fields: dict, message: str) -> None:
    with pytest.raises(ConfigError) as error:
        WebConfig(**fields)
    assert str(error.value).startswith(message) and error.value.key == message.split(":")[0]


def test_a_bad_web_setting_in_the_file_names_file_and_line(tmp_path: Path) -> None:
    config = tmp_path / "config.toml"
    config.write_text("[daemon]\nmax_pending = 8\n\n[web]\nport = 99999\n")
    result = babi("web", "url", "--config", str(config), "--socket", str(tmp_path / "none.sock"))
    assert result.returncode == 1 and f"{config}:5" in result.stderr and "web.port" in result.stderr


def test_babi_web_url_without_a_daemon_prints_what_it_will_serve(tmp_path: Path) -> None:
    config = tmp_path / "config.toml"
    config.write_text("[web]\nport = 9911\n")
    out = babi("web", "url", "--config", str(config), "--socket", str(tmp_path / "none.sock"))
    assert out.returncode == 0 and out.stdout.strip() == "http://127.0.0.1:9911/"
    assert "no daemon is running" in out.stderr
    config.write_text("[web]\nenabled = false\n")
    off = babi("web", "url", "--config", str(config), "--socket", str(tmp_path / "none.sock"))
    assert off.returncode == 1 and "web.enabled = false" in off.stderr


def test_the_token_is_made_once_with_mode_0600_and_a_readable_one_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "state" / "web-token"
    token = load_or_create_token(path)
    assert len(token) >= 40 and stat.S_IMODE(path.stat().st_mode) == 0o600
    assert stat.S_IMODE(path.parent.stat().st_mode) == 0o700
    assert load_or_create_token(path) == token
    os.chmod(path, 0o644)
    with pytest.raises(ConfigError, match="can be read by other users"):
        load_or_create_token(path)
    os.chmod(path, 0o600)
    path.write_text("short\n")
    with pytest.raises(ConfigError, match="no usable token"):
        load_or_create_token(path)


def test_a_non_loopback_bind_needs_the_token(web_factory, browser: Browser) -> None:
    web = web_factory(config='[web]\nhost = "0.0.0.0"\nport = 0\n[face]\nneutral = "sadness"\n', pty=False)
    status = web.status()["web"]
    assert status["token_required"] is True and status["url"].startswith("http://0.0.0.0:")
    port = int(status["url"].rsplit(":", 1)[1].strip("/"))
    base = f"http://127.0.0.1:{port}"  # the tests talk over loopback only
    state = Path(web.daemon.env["BABI_STATE_DIR"])
    token_file = state / "web-token"
    token = token_file.read_text().strip()
    assert stat.S_IMODE(token_file.stat().st_mode) == 0o600

    for path in ("/", "/face", "/api/status", "/static/face.js", "/favicon.ico"):
        code, body, _ = http(base + path)
        assert code == 401 and "babi web url" in body["error"], path
    assert http(base + "/api/status?token=wrong")[0] == 401
    assert http(base + "/api/status", headers={"Authorization": "Bearer wrong"})[0] == 401
    code, body, _ = http(base + "/api/stop", method="POST", headers={"Content-Type": "application/json"}, body=b"{}")
    assert code == 401
    code, body, _ = http(base + "/api/status", headers={"Authorization": f"Bearer {token}"})
    assert code == 200 and body["ok"] is True and body["web"]["token_required"] is True
    assert run_async(ws_status(f"ws://127.0.0.1:{port}/events")) == 401
    assert run_async(ws_status(f"ws://127.0.0.1:{port}/events?token={token}")) == 101

    code, _, headers = http(f"{base}/face?token={token}", headers={"Accept": "text/html"})
    assert code == 302 and headers["Location"] == "/face"  # the token leaves the address bar
    assert "HttpOnly" in headers["Set-Cookie"] and "SameSite=Strict" in headers["Set-Cookie"]

    config = str(web.daemon.socket.parent / "config.toml")
    printed = babi("web", "url", "--config", config, "--socket", str(web.daemon.socket), env=web.daemon.env)
    assert printed.returncode == 0, printed.stderr
    url = printed.stdout.strip()
    assert url.endswith(f":{port}/?token={token}") and "0.0.0.0" not in url
    face_url = babi("web", "url", "--face", "--config", config, "--socket", str(web.daemon.socket), env=web.daemon.env)
    assert face_url.stdout.strip().endswith(f":{port}/face?token={token}")

    # In the browser: the printed URL (over loopback) opens both pages, which then work.
    web.url = f"{base}/"
    control = web.page(f"?token={token}", DESKTOP)
    control.wait_for_function("() => document.querySelectorAll('#commands button').length > 0", timeout=10_000)
    assert control.url == f"{base}/"
    face = web.page("face", PHONE)  # the cookie is enough now
    face.wait_for_function("() => document.getElementById('face').dataset.emotion === 'sadness'", timeout=10_000)
    stranger = browser.new_page()  # another browser profile, no cookie
    response = stranger.goto(f"{base}/face")
    assert response is not None and response.status == 401
    stranger.close()


def test_pages_of_other_origins_cannot_use_babi(web_factory, browser: Browser) -> None:
    web = web_factory(pty=False)
    port = int(web.url.rsplit(":", 1)[1].strip("/"))
    events = f"ws://127.0.0.1:{port}/events"
    assert run_async(ws_status(events, {"Origin": "http://evil.example"})) == 403
    assert run_async(ws_status(events, {"Origin": f"http://127.0.0.1:{port}"})) == 101
    assert run_async(ws_status(events)) == 101  # programs send no Origin
    json_post = {"Content-Type": "application/json", "Origin": "http://evil.example"}
    code, body, _ = http(web.url + "api/say", method="POST", headers=json_post, body=b'{"text": "open"}')
    assert code == 403 and "evil.example" in body["error"]
    code, body, _ = http(web.url, headers={"Host": "evil.example"})  # DNS rebinding
    assert code == 403 and "not this machine" in body["error"]

    # A real page elsewhere tries: its websocket is refused and its posts do nothing.
    evil = browser.new_page()

    def serve(route: Route) -> None:
        route.fulfill(body="<!doctype html><title>elsewhere</title>", content_type="text/html")

    evil.route("http://evil.test/**", serve)
    evil.goto("http://evil.test/")
    outcome = evil.evaluate(
        """async (port) => {
          const ws = await new Promise((resolve) => {
            const socket = new WebSocket(`ws://127.0.0.1:${port}/events`);
            socket.onopen = () => resolve("open");
            socket.onerror = () => resolve("refused");
          });
          let post = "sent";
          try {
            await fetch(`http://127.0.0.1:${port}/api/say`, {method: "POST", mode: "no-cors",
              headers: {"Content-Type": "text/plain"}, body: JSON.stringify({text: "evil dance"})});
          } catch (err) { post = "failed"; }
          return {ws, post};
        }""",
        port,
    )
    evil.close()
    assert outcome["ws"] == "refused"
    page = web.page("", DESKTOP)
    page.wait_for_function("() => document.querySelectorAll('#commands button').length > 0", timeout=10_000)
    heard = page.evaluate(
        "[...document.querySelectorAll('#conversation tbody td:first-child')].map(td => td.textContent)"
    )
    assert "evil dance" not in heard
    assert "evil dance" not in web.daemon.log()


def test_an_allowed_origin_may_use_the_event_stream(web_factory) -> None:
    web = web_factory(config='[web]\nport = 0\nallowed_origins = ["http://kiosk.example:8080"]\n', pty=False)
    events = web.url.replace("http://", "ws://") + "events"
    assert run_async(ws_status(events, {"Origin": "http://kiosk.example:8080"})) == 101
    assert run_async(ws_status(events, {"Origin": "http://kiosk.example:8081"})) == 403
