"""Debian's chromium, as the browser tests and the web benchmark launch it through
Playwright (`playwright install` cannot fetch a browser on these machines)."""

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]
