"""The face page and the control page in real headless Chromium, on a daemon that runs as its
own process with the emulator on a pty (the real serial transport)."""

from __future__ import annotations

import json
import time

from playwright.sync_api import Page

from babi.design import face as face_py
from babi.design.store import EMOTIONS, DesignStore
from firmware_emulator.emulator import Emulator
from tests.conftest import babi
from tests.web.conftest import DESKTOP, PHONE, PHONE_LANDSCAPE, SCREENSHOTS, WEB_CONFIG, WebDaemon
from tests.web.svg_compare import mismatches

SVG_OPEN = '<svg xmlns="http://www.w3.org/2000/svg" width="200" height="200" viewBox="0 0 200 200">'

RECORD_FACE = """() => {
  const svg = document.getElementById("face");
  window.faceLog = [];
  const note = () => window.faceLog.push({
    t: (performance.timeOrigin + performance.now()) / 1000,
    frame: svg.dataset.frame, emotion: svg.dataset.emotion, speaking: svg.dataset.speaking,
  });
  new MutationObserver(note).observe(svg, {attributes: true, attributeFilter: ["data-frame", "data-emotion"]});
  note();
}"""


def drawn_face(page: Page) -> str:
    """The page's face at rest (not mid-blink) as one SVG document, read in one go."""
    handle = page.wait_for_function(
        """() => {
          const svg = document.getElementById("face");
          if (svg.dataset.frame !== "a") return null;
          return document.getElementById("screen").innerHTML + document.getElementById("features").innerHTML;
        }""",
        timeout=10_000,
    )
    return SVG_OPEN + handle.json_value() + "</svg>"


def wait_for_hello(page: Page) -> None:
    page.wait_for_function("() => document.querySelectorAll('#commands button').length > 0", timeout=10_000)


def replay(timing: list[tuple[str, float]]) -> dict:
    """Where an emulator ends, at rest, fed these codes at these (monotonic) times."""
    emulator = Emulator(start_time=timing[0][1])
    for code, t in timing:
        emulator.feed(code.encode(), t)
    emulator.advance(timing[-1][1] + 1.0)
    return emulator.state()


def frames_after(web: WebDaemon, t0: float) -> list[dict]:
    assert web.emulator is not None
    return [f for f in web.emulator.frames() if f["mono"] > t0]


def test_the_face_page_draws_each_shipped_emotion_as_the_face_model_does(web_factory, tmp_path) -> None:
    web = web_factory()
    store = DesignStore(tmp_path / "designs")
    for emotion in EMOTIONS:
        page = web.page(f"face?emotion={emotion}", PHONE)
        page.wait_for_function(f"() => document.getElementById('face').dataset.emotion === '{emotion}'", timeout=10_000)
        genes = list(store.load(emotion).genes.values)
        assert mismatches(face_py.face_svg(genes), drawn_face(page)) == [], emotion
        box = page.locator("#face").bounding_box()
        assert box is not None and box["width"] == PHONE["width"]  # fills the phone's width
        page.screenshot(path=str(SCREENSHOTS / f"web_face_{emotion}_phone.png"))
        page.close()
    landscape = web.page("face", PHONE_LANDSCAPE)
    landscape.wait_for_function("() => document.getElementById('face').dataset.emotion === 'sadness'")
    box = landscape.locator("#face").bounding_box()
    assert box is not None and box["height"] == PHONE_LANDSCAPE["height"]
    landscape.screenshot(path=str(SCREENSHOTS / "web_face_landscape.png"))
    desktop = web.page("face", DESKTOP)
    desktop.wait_for_function("() => document.getElementById('face').dataset.emotion === 'sadness'")
    desktop.screenshot(path=str(SCREENSHOTS / "web_face_desktop.png"))


def test_the_face_blinks_at_rest(web_factory) -> None:
    web = web_factory()
    page = web.page("face", PHONE)
    page.wait_for_function("() => document.getElementById('face').dataset.emotion === 'sadness'")
    page.evaluate(RECORD_FACE)
    page.wait_for_function("() => window.faceLog.some(e => e.frame === 'blink')", timeout=10_000, polling=50)
    page.wait_for_function("() => window.faceLog[window.faceLog.length - 1].frame === 'a'", timeout=2000, polling=50)
    log = page.evaluate("window.faceLog")
    blink = next(i for i, e in enumerate(log) if e["frame"] == "blink")
    assert 0.08 < log[blink + 1]["t"] - log[blink]["t"] < 0.5  # eyes shut briefly, then open


def test_are_you_happy_changes_the_face_and_the_mouth_moves_exactly_while_speech_plays(web_factory) -> None:
    # espeak-ng writes the answer to a WAV file and speaking lasts as long as that audio.
    web = web_factory(config=WEB_CONFIG + '[speech]\nengine = "wavfile"\n')
    page = web.page("face", PHONE)
    page.wait_for_function("() => document.getElementById('face').dataset.emotion === 'sadness'")
    page.evaluate(RECORD_FACE)
    reply = json.loads(web.daemon.say("Are you happy?", "--json").stdout)
    assert reply["reply"] == "I am very happy to meet you." and reply["emotion"] == "pleasure"
    page.wait_for_function(
        "() => window.babi.marks.some(m => m.type === 'speaking_finished')"
        " && document.getElementById('face').dataset.emotion === 'sadness'",
        timeout=15_000,
    )
    time.sleep(1.0)  # long enough for two more talking frames, if the mouth had kept on
    log = page.evaluate("window.faceLog")
    marks = page.evaluate("window.babi.marks")
    started = next(m for m in marks if m["type"] == "speaking_started")["wall"]
    finished = next(m for m in marks if m["type"] == "speaking_finished")["wall"]
    assert finished - started > 1.0  # the WAV of the answer, not an instant
    emotions = [e["emotion"] for e in log]
    assert "pleasure" in emotions and emotions[-1] == "sadness"  # the answer's face, then neutral again
    talking = [e for e in log if e["frame"] in ("b", "c")]
    assert {e["frame"] for e in talking} == {"b", "c"} and len(talking) >= 3  # a -> b -> c, repeating
    assert all(started <= e["t"] <= finished + 0.1 for e in talking)  # only while the speech plays
    assert all(e["emotion"] == "pleasure" for e in talking)
    assert page.evaluate("document.getElementById('face').dataset.frame") in ("a", "blink")
    at_rest = next(e for e in log if e["t"] >= finished and e["frame"] == "a")
    assert at_rest["t"] - finished < 0.1
    assert web.status()["face"] == {
        "emotion": "sadness",
        "speaking": False,
        "designs": sorted(EMOTIONS),
        "output": None,
    }


def test_the_face_page_says_when_the_body_is_not_connected(web_factory) -> None:
    web = web_factory()
    page = web.page("face", PHONE)
    page.wait_for_function("() => document.getElementById('face').dataset.link === 'connected'")
    assert page.locator("#banner").is_hidden()
    assert web.emulator is not None
    web.emulator.stop()  # the body goes away: the serial line hangs up
    page.wait_for_function("() => document.getElementById('face').dataset.link !== 'connected'", timeout=10_000)
    banner = page.locator("#banner")
    assert banner.is_visible() and banner.inner_text().startswith("body not connected")
    page.screenshot(path=str(SCREENSHOTS / "web_face_no_body_phone.png"))


def test_stop_on_the_control_page_during_a_dance_puts_00000_on_the_pty_within_100_ms(web_factory) -> None:
    web = web_factory()
    page = web.page("", DESKTOP)
    wait_for_hello(page)
    t_dance = time.monotonic()
    page.click("#commands button[data-name='dance']")
    page.wait_for_function("() => document.getElementById('answer').textContent === 'Okay!'", timeout=10_000)
    deadline = time.monotonic() + 5
    while not [f for f in frames_after(web, t_dance) if f["code"] != "00000+"] and time.monotonic() < deadline:
        time.sleep(0.02)
    time.sleep(0.5)  # mid-dance
    dancing = frames_after(web, t_dance)
    assert dancing and dancing[-1]["code"] != "00000+"
    page.evaluate(
        """() => document.getElementById("stop").addEventListener("click",
             () => { window.stopClicked = (performance.timeOrigin + performance.now()) / 1000; })"""
    )
    wall_minus_mono = time.time() - time.monotonic()
    t_press = time.monotonic()
    page.click("#stop")
    deadline = time.monotonic() + 3
    while not [f for f in frames_after(web, t_press) if f["code"] == "00000+"] and time.monotonic() < deadline:
        time.sleep(0.005)
    stop_frame = next(f for f in frames_after(web, t_press) if f["code"] == "00000+")
    clicked = page.evaluate("window.stopClicked") - wall_minus_mono
    assert stop_frame["mono"] - clicked < 0.100, f"click -> 00000+ took {1000 * (stop_frame['mono'] - clicked):.1f} ms"
    assert stop_frame["mono"] - t_press < 0.250  # even counting Playwright's own click machinery
    page.wait_for_function("() => document.getElementById('answer').textContent === 'stopped'")
    time.sleep(0.5)
    assert all(f["code"] == "00000+" for f in frames_after(web, stop_frame["mono"]))  # and it stays stopped
    assert web.status()["body"]["motion"] is None


def test_the_text_box_and_the_buttons_go_the_way_of_babi_say(web_factory) -> None:
    web = web_factory()
    page = web.page("", PHONE)
    wait_for_hello(page)
    page.fill("#say-text", "Are you happy?")
    page.press("#say-text", "Enter")
    page.wait_for_function(
        "() => document.getElementById('answer').textContent === 'I am very happy to meet you.'", timeout=10_000
    )
    row = page.locator("#conversation tbody tr").first
    row.locator("td").nth(2).wait_for()
    page.wait_for_function("() => document.querySelector('#conversation tbody tr').dataset.replied === 'true'")
    assert row.locator("td").nth(0).inner_text() == "Are you happy?"
    assert row.locator("td").nth(1).inner_text() == "chat"
    assert row.locator("td").nth(2).inner_text() == "I am very happy to meet you. (pleasure)"

    t0 = time.monotonic()
    page.click("#commands button[data-name='open']")
    page.wait_for_function("() => document.getElementById('answer').textContent === 'Hello, I am BaBi.'")
    page.wait_for_function(
        "() => document.querySelector('#conversation tbody tr td:nth-child(2)').textContent === 'command open'"
    )
    deadline = time.monotonic() + 5
    while not any(f["code"] == "00002+" for f in frames_after(web, t0)) and time.monotonic() < deadline:
        time.sleep(0.02)
    assert frames_after(web, t0)[0]["code"] == "00002+"  # Fig. 35: the upper joint first
    page.screenshot(path=str(SCREENSHOTS / "web_control_phone.png"), full_page=True)

    time.sleep(3.5)  # open ends
    t1 = time.monotonic()
    page.click("#motions button[data-name='nod']")
    page.wait_for_function("() => document.getElementById('answer').textContent === 'playing nod'")
    deadline = time.monotonic() + 5
    while not frames_after(web, t1) and time.monotonic() < deadline:
        time.sleep(0.02)
    assert frames_after(web, t1), "the nod button sent nothing to the body"
    status = page.locator("#status dd[data-key='body']")
    assert "connected" in status.inner_text()


def test_the_live_body_view_moves_during_come_on_at_20_hz_or_more(web_factory) -> None:
    web = web_factory()
    received: list[dict] = []
    page = web.page("", DESKTOP, received=received)
    wait_for_hello(page)
    assert page.evaluate("window.babi.body.source") == "shadow"  # a body on a serial line
    before = page.evaluate("window.babi.body.state")
    drawn_before = page.evaluate("window.babi.body.drawn")
    clicked, t_click_mono = time.time(), time.monotonic()
    page.click("#commands button[data-name='come_on']")
    page.wait_for_function("() => document.getElementById('answer').textContent !== ''", timeout=10_000)
    time.sleep(2.6)  # come on: 0.9 s + 0.9 s, then still
    marks = [m for m in page.evaluate("window.babi.marks") if m["type"] == "body"]
    after = page.evaluate("window.babi.body.state")
    moved = [m for m in marks if m["wall"] >= clicked]
    span = moved[-1]["applied"] - moved[0]["applied"]
    rate = (len(moved) - 1) / span
    assert span > 1.5 and rate >= 20, f"{len(moved)} body frames over {span:.2f} s: {rate:.1f} Hz"
    assert page.evaluate("window.babi.body.drawn") - drawn_before >= 0.8 * 20 * 1.5  # drawn, not only received
    dist = ((after["x_m"] - before["x_m"]) ** 2 + (after["y_m"] - before["y_m"]) ** 2) ** 0.5
    assert dist > 0.05 and abs(after["heading_deg"] - before["heading_deg"]) > 5
    # The shadow model rests where the emulator behind the pty rests (a stop now logs its state).
    assert web.emulator is not None
    t_stop = time.monotonic()
    assert babi("stop", "--socket", str(web.daemon.socket), env=web.daemon.env).returncode == 0
    deadline = time.monotonic() + 3
    while not frames_after(web, t_stop) and time.monotonic() < deadline:
        time.sleep(0.02)
    real = frames_after(web, t_stop)[-1]["state"]
    # The shadow is an emulator fed the codes at the times babi sent them; the emulator
    # behind the pty got them when it read them (both on this host's monotonic clock). On a
    # loaded host those differ by tens of ms, so each is checked against a replay of its own
    # timing, and the two may differ by what those milliseconds make. The emulator's result
    # also depends a little on how its time was cut into advance() calls (the remainder step;
    # up to 0.5 deg and 1 mm on this motion with random cuts of 0.1-30 ms): hence 1 deg, 2 mm.
    sent = [(m["code"], m["t"]) for m in received if m["type"] == "code_sent" and m["t"] >= t_click_mono]
    read = [(f["code"], f["mono"]) for f in frames_after(web, t_click_mono)]
    assert [c for c, _ in sent[:3]] == [c for c, _ in read[:3]] == ["01000+", "00100+", "00000+"]
    for name, drawn, timing in (("shadow", after, sent[:3]), ("pty emulator", real, read[:3])):
        expected = replay(timing)
        off_mm = 1000 * ((drawn["x_m"] - expected["x_m"]) ** 2 + (drawn["y_m"] - expected["y_m"]) ** 2) ** 0.5
        off_deg = abs(drawn["heading_deg"] - expected["heading_deg"])
        assert off_mm < 2.0 and off_deg < 1.0, f"{name}: {off_mm:.2f} mm, {off_deg:.2f} deg off its replay {timing}"
    page.screenshot(path=str(SCREENSHOTS / "web_control_desktop.png"), full_page=True)


def test_babi_web_url_needs_no_token_on_loopback(web_factory) -> None:
    web = web_factory()
    out = babi("web", "url", "--socket", str(web.daemon.socket), env=web.daemon.env)
    assert out.returncode == 0 and out.stdout.strip() == web.url
    face = babi("web", "url", "--face", "--socket", str(web.daemon.socket), env=web.daemon.env)
    assert face.stdout.strip() == web.url + "face"
    status = babi("status", "--socket", str(web.daemon.socket), env=web.daemon.env).stdout
    assert f"web:    {web.url} (face page {web.url}face)" in status


def test_an_unknown_pinned_emotion_shows_the_live_face(web_factory) -> None:
    web = web_factory()
    page = web.page("face?emotion=boredom", PHONE)
    page.wait_for_function("() => document.getElementById('face').dataset.emotion === 'sadness'", timeout=10_000)
