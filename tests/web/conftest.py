"""The web bench: headless Chromium (Debian's, driven by Playwright) on pages served by a
daemon that runs as its own process with the emulator on a pty."""

from __future__ import annotations

import asyncio
import json
import shutil
from collections.abc import Coroutine, Iterator
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypeVar

import pytest
from playwright.sync_api import Browser, BrowserContext, ConsoleMessage, Page, Playwright, sync_playwright

from tests.conftest import REPO, DaemonProcess, EmulatorProcess, babi, start_daemon, start_emulator
from tests.support.browser import CHROMIUM, CHROMIUM_ARGS

T = TypeVar("T")
PHONE = {"width": 360, "height": 740}
PHONE_LANDSCAPE = {"width": 740, "height": 360}
DESKTOP = {"width": 1280, "height": 900}
SCREENSHOTS = REPO / "docs" / "img"
WEB_CONFIG = '[web]\nport = 0\n[face]\nneutral = "sadness"\n'
"""Port 0: tests run side by side. A neutral face other than pleasure, so "Are you happy?"
visibly changes it."""


def run_async(coro: Coroutine[Any, Any, T]) -> T:
    """Run `coro` to the end in a thread of its own: sync Playwright keeps a loop running in
    this one."""
    with ThreadPoolExecutor(1) as pool:
        return pool.submit(asyncio.run, coro).result()


def launch(playwright: Playwright) -> Browser:
    if shutil.which(CHROMIUM) is None:
        pytest.fail(f"{CHROMIUM} is missing: apt-get install chromium (scripts/test does)")
    return playwright.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)


@pytest.fixture(scope="module")
def browser() -> Iterator[Browser]:
    """One Chromium per test module: sync Playwright keeps an event loop running in this
    thread while it is open, which async tests (other modules) cannot share."""
    with sync_playwright() as playwright:
        browser = launch(playwright)
        try:
            yield browser
        finally:
            browser.close()


@dataclass
class WebDaemon:
    """A daemon with its web server, and the pages opened on it (checked for console errors)."""

    daemon: DaemonProcess
    url: str
    browser: Browser
    emulator: EmulatorProcess | None = None
    pages: list[Page] = field(default_factory=list)
    console: list[str] = field(default_factory=list)
    context: BrowserContext | None = None

    def page(self, path: str = "", viewport: dict[str, int] = PHONE, *, received: list[dict] | None = None) -> Page:
        """A page in this daemon's own browser profile (pages share its cookies); with
        `received`, every message its websockets get is appended there."""
        if self.context is None:
            self.context = self.browser.new_context()
        page = self.context.new_page()
        page.set_viewport_size(viewport)
        page.on("console", self._on_console)
        page.on("pageerror", lambda exc: self.console.append(f"page error: {exc}"))
        if received is not None:
            page.on(
                "websocket",
                lambda ws: ws.on("framereceived", lambda data: received.append(json.loads(data))),
            )
        self.pages.append(page)
        page.goto(self.url + path)
        return page

    def _on_console(self, message: ConsoleMessage) -> None:
        if message.type in ("error", "assert"):
            self.console.append(f"console {message.type}: {message.text} at {message.location}")

    def status(self) -> dict:
        result = babi("status", "--json", "--socket", str(self.daemon.socket), env=self.daemon.env)
        assert result.returncode == 0, result.stderr
        return json.loads(result.stdout)

    def close_pages(self) -> None:
        for page in self.pages:
            page.close()
        self.pages.clear()
        if self.context is not None:
            self.context.close()
            self.context = None


def web_url(daemon: DaemonProcess) -> str:
    status = json.loads(babi("status", "--json", "--socket", str(daemon.socket), env=daemon.env).stdout)
    assert status["web"]["state"] == "serving", status["web"]
    return status["web"]["url"]


@pytest.fixture
def web_factory(tmp_path: Path, browser: Browser) -> Iterator:
    """``web_factory(config=..., pty=True)``: a daemon (body on the pty emulator, or the
    in-process one with ``pty=False``) and its pages; every page is checked for console errors."""
    started: list[WebDaemon] = []
    emulators: list[EmulatorProcess] = []

    def factory(*args: str, config: str = WEB_CONFIG, pty: bool = True, name: str = "d", **kwargs) -> WebDaemon:
        home = tmp_path / f"{name}{len(started)}"
        home.mkdir()
        emulator = None
        if pty:
            emulator = start_emulator(home / "frames.jsonl")
            emulators.append(emulator)
            args = ("--port", emulator.pty, *args)
        daemon = start_daemon(home, *args, config=config, **kwargs)
        web = WebDaemon(daemon=daemon, url=web_url(daemon), browser=browser, emulator=emulator)
        started.append(web)
        return web

    yield factory
    console = []
    for web in started:
        web.close_pages()
        console += web.console
        log = web.daemon.stop()
        assert "Traceback" not in log, log[-3000:]
    for emulator in emulators:
        emulator.stop()
    assert console == [], "the browser console had errors:\n" + "\n".join(console)
