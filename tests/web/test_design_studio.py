"""The design studio on the daemon's web server: mounted at /design/ behind the same checks,
playing on the daemon's body, and a saved design is the daemon's at once."""

from __future__ import annotations

import json
import urllib.error
import urllib.request
from pathlib import Path

from .conftest import DESKTOP, WEB_CONFIG


def test_the_daemons_studio_designs_plays_and_saves_live(web_factory, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    # the test's own design store: a saved design must not land in the user's
    web = web_factory(config=WEB_CONFIG + f'designs_dir = "{tmp_path / "designs"}"\n')
    page = web.page("design/?session=surprise", DESKTOP)
    page.wait_for_selector("body[data-ready=true]")
    assert page.get_attribute("body", "data-session") == "surprise"
    page.click("#evolve")
    page.wait_for_selector(".tile[data-side=child]")
    page.click(".tile[data-pair='0'][data-side='child']")
    page.click("#add-case")
    page.wait_for_selector(".case[data-index='0']")  # the page's CSP allows no eval: selectors only

    # the daemon's body is closed: the studio will not play a designed motion on it
    assert page.is_disabled("#play")
    page.click("#open-body")
    page.wait_for_selector("#body-status[data-open='true'][data-playing='']", timeout=15_000)
    assert web.status()["body"]["form"] == "open"

    genes = page.get_attribute("#selected-genes", "data-genes")
    assert genes is not None
    page.fill("#save-name", "surprise")
    with page.expect_response(lambda r: r.url.endswith("/save")) as saved:
        page.click("#save")
    assert saved.value.json()["result"]["name"] == "surprise"
    status = web.status()
    assert status["face"] is not None
    # the daemon answers a surprising question with the saved design's motion, no restart
    reply = json.loads(web.daemon.say("Guess what!", "--json").stdout)
    assert reply["emotion"] == "surprise" and reply["motion"] == "emotion_surprise"
    with urllib.request.urlopen(web.url + "design/api/session/surprise", timeout=10) as r:
        state = json.loads(r.read())
    assert "surprise" in state["saved"]
    assert (tmp_path / "designs" / "surprise.json").is_file()

    # the web server's Origin check covers the studio too
    request = urllib.request.Request(
        web.url + "design/api/session/surprise/evolve",
        data=b"{}",
        headers={"Content-Type": "application/json", "Origin": "http://evil.example"},
        method="POST",
    )
    try:
        urllib.request.urlopen(request, timeout=10)
        raise AssertionError("a foreign Origin reached the studio")
    except urllib.error.HTTPError as exc:
        assert exc.code == 403
