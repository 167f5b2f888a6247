"""The face model in the page (babi/design/face.js) draws what babi/design/face.py draws."""

from __future__ import annotations

import random
from importlib import resources

from playwright.sync_api import Browser, Page, Route

from babi.design import face as face_py
from babi.design.store import EMOTIONS, DesignStore
from tests.web.svg_compare import mismatches

ORIGIN = "http://face-model.test"
PAGE = '<!doctype html><script type="module">import * as f from "/face.js"; window.face = f;</script>'


def model_page(browser: Browser) -> Page:
    """A page with face.js as a module, served by Playwright's router (no network, no server)."""
    source = resources.files("babi.design").joinpath("face.js").read_text()
    page = browser.new_page()
    errors: list[str] = []
    page.on("pageerror", lambda exc: errors.append(str(exc)))

    def serve(route: Route) -> None:
        if route.request.url.endswith("/face.js"):
            route.fulfill(body=source, content_type="text/javascript")
        else:
            route.fulfill(body=PAGE, content_type="text/html")

    page.route(f"{ORIGIN}/**", serve)
    page.goto(f"{ORIGIN}/")
    page.wait_for_function("window.face !== undefined", timeout=5000)
    assert errors == []
    return page


def js_svg(page: Page, genes: list[float], frame: str) -> str:
    return page.evaluate("([g, frame]) => window.face.faceSvg(g, {frame})", [genes, frame])


def test_every_shipped_design_in_every_talking_frame(browser: Browser, tmp_path) -> None:
    page = model_page(browser)
    store = DesignStore(tmp_path)
    compared = 0
    for emotion in EMOTIONS:
        genes = list(store.load(emotion).genes.values)
        for frame in face_py.TALK_FRAMES:
            problems = mismatches(face_py.face_svg(genes, frame=frame), js_svg(page, genes, frame))
            assert problems == [], f"{emotion} frame {frame}: {problems}"
            compared += 1
    assert compared == len(EMOTIONS) * 3
    page.close()


def test_random_genes_and_the_edges_of_the_gene_range(browser: Browser) -> None:
    page = model_page(browser)
    rng = random.Random(12)
    cases = [[0] * 10, [10] * 10, [5] * 10, [0, 10] * 5, [10, 0] * 5]
    cases += [[rng.randint(0, 10) for _ in range(10)] for _ in range(60)]
    cases += [[round(rng.uniform(0, 10), 3) for _ in range(10)] for _ in range(60)]
    for genes in cases:
        for frame in face_py.TALK_FRAMES:
            problems = mismatches(face_py.face_svg(genes, frame=frame), js_svg(page, genes, frame))
            assert problems == [], f"genes {genes} frame {frame}: {problems}"
    page.close()


def test_constants_and_checks_agree(browser: Browser) -> None:
    page = model_page(browser)
    assert page.evaluate("window.face.TALK_PERIOD_MS") == face_py.TALK_PERIOD_MS
    assert page.evaluate("window.face.TALK_FRAMES") == list(face_py.TALK_FRAMES)
    assert page.evaluate("[window.face.GENE_MIN, window.face.GENE_MAX]") == [face_py.GENE_MIN, face_py.GENE_MAX]
    error = page.evaluate(
        "() => { try { window.face.faceParams([1, 2, 11, 0, 0, 0]); } catch (e) { return e.message; } }"
    )
    assert error == "face gene p3 must be within 0..10, got 11"
    error = page.evaluate(
        "() => { try { window.face.talking(window.face.faceParams([5,5,5,5,5,5]), 'd'); } catch (e) { return e.message; } }"
    )
    assert error == "talking frame must be one of a, b, c, got d"
    page.close()
