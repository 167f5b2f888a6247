"""The studio page in real headless Chromium (Debian's, driven by Playwright) against a real
studio server on 127.0.0.1 with an emulated body: the buttons work, the page draws the same
face and figure as the Python models, and simulated users reach the same result through the
page as through the API."""

from __future__ import annotations

import asyncio
import os
import re
import shutil
import sys
from collections.abc import AsyncIterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from aiohttp import web

from babi.design.face import face_svg
from babi.design.store import DesignStore
from babi.design.studio import EmulatorBody, create_studio_app
from babi.design.studio.serve import standalone_app
from babi.design.wireframe import body_model
from tests.support.browser import CHROMIUM, CHROMIUM_ARGS

if shutil.which(CHROMIUM) is None:
    pytest.fail(f"{CHROMIUM} is missing: apt-get install chromium (scripts/test does)", pytrace=False)
from playwright.async_api import Page, async_playwright

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
import iec_study as study


@dataclass
class Studio:
    url: str
    page: Page
    body: EmulatorBody
    store: DesignStore
    console: list[str]


@pytest.fixture
async def studio(tmp_path: Path) -> AsyncIterator[Studio]:
    store = DesignStore(tmp_path / "store")
    async with EmulatorBody() as body:
        runner = web.AppRunner(standalone_app(store, body, work_dir=tmp_path / "work"), shutdown_timeout=0.5)
        await runner.setup()
        site = web.TCPSite(runner, "127.0.0.1", 0)
        await site.start()
        url = f"http://127.0.0.1:{runner.addresses[0][1]}/design/"
        try:
            async with async_playwright() as p:
                browser = await p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
                try:
                    page = await browser.new_page(viewport={"width": 1400, "height": 1000})
                    console: list[str] = []
                    page.on("console", lambda m: console.append(f"{m.type}: {m.text}") if m.type == "error" else None)
                    page.on("pageerror", lambda e: console.append(f"pageerror: {e}"))
                    await page.goto(url)
                    await page.wait_for_selector("body[data-ready=true]", timeout=10_000)
                    yield Studio(url, page, body, store, console)
                finally:
                    await browser.close()
        finally:
            await runner.cleanup()


async def click(page: Page, selector: str, *, expect_op: str | None = None) -> dict[str, Any] | None:
    """Click; if it posts an operation, wait until the page shows the state it answered with."""
    if expect_op is None:
        await page.click(selector)
        return None
    async with page.expect_response(lambda r: r.url.endswith(f"/{expect_op}") and r.request.method == "POST") as info:
        await page.click(selector)
    body = await (await info.value).json()
    if body["ok"]:
        await page.wait_for_function(f"Number(document.body.dataset.revision) >= {body['revision']}")
    return body


async def tiles(page: Page) -> list[list[str | None]]:
    return await page.evaluate(
        "[...document.querySelectorAll('.pair')].map(r => [...r.querySelectorAll('.tile')].map(t => t.dataset.genes || null))"
    )


async def test_the_buttons_work(studio: Studio) -> None:
    page = studio.page
    assert (await tiles(page))[0][1] is None
    await click(page, "#evolve", expect_op="evolve")
    before = await tiles(page)
    assert all(child is not None for _, child in before)

    await click(page, "input.pick[data-pair='0'][data-side='child']", expect_op="pick")
    assert await page.is_checked("input.pick[data-pair='0'][data-side='child']")
    await click(page, "#select", expect_op="select")
    after = await tiles(page)
    assert after[0][0] == before[0][1] and after[0][1] is None  # the picked child is the parent now
    assert await page.get_attribute("body", "data-generation") == "1"

    # select a parent, raise the score twice, add it to the case base
    await click(page, ".tile[data-pair='3'][data-side='parent']")
    start = float(await page.text_content("#score-value") or "nan")
    await click(page, "#score-up")
    await click(page, "#score-up")
    await click(page, "#add-case", expect_op="add_case")
    assert await page.locator(".case").count() == 1
    assert float(await page.text_content(".case .case-score") or "nan") == start + 1.0

    # the up/down editors change the enlarged face at once; Apply edit sets the genes
    svg_before = await page.inner_html("#enlarged")
    await click(page, ".tile[data-pair='5'][data-side='parent']")
    await click(page, ".gene-editor[data-gene='4'] .up")
    await click(page, ".gene-editor[data-gene='4'] .up")
    assert await page.inner_html("#enlarged") != svg_before
    edited = await page.get_attribute("#selected-genes", "data-genes")
    await click(page, "#apply-edit", expect_op="edit")
    assert (await tiles(page))[5][0] == edited

    # the automatic search: needs a case (there is one), runs, stops
    await click(page, "#search-toggle", expect_op="search")
    await page.wait_for_function("Number(document.body.dataset.searchGenerations) >= 2", timeout=10_000)
    await click(page, "#search-toggle", expect_op="search")
    assert await page.get_attribute("body", "data-search") == "off"
    await click(page, "#fast-forward", expect_op="fast_forward")
    assert await page.locator(".suggestion").count() > 0
    shots = os.environ.get("BABI_DOC_SCREENSHOTS")
    if shots:  # docs/design.md's picture: BABI_DOC_SCREENSHOTS=docs/img pytest ... -k buttons
        await click(page, ".suggestion >> nth=0")
        await page.screenshot(path=str(Path(shots) / "design_studio.png"))

    # keep a suggestion as a case; re-evaluate and remove cases
    await click(page, ".suggestion >> nth=0")
    await click(page, "#add-case", expect_op="add_case")
    assert await page.locator(".case").count() == 2
    score = await page.text_content(".case[data-index='0'] .case-score")
    await click(page, ".case[data-index='0'] .rescore-down", expect_op="rescore_case")
    assert await page.text_content(".case[data-index='0'] .case-score") != score
    await click(page, ".case[data-index='1'] .remove", expect_op="remove_case")
    assert await page.locator(".case").count() == 1

    parents = [p for p, _ in await tiles(page)]
    await click(page, "#reset", expect_op="reset")
    assert [p for p, _ in await tiles(page)] != parents

    # one session per emotion
    await click(page, ".emotion-tab[data-name='anger']")
    await page.wait_for_function("document.body.dataset.session === 'anger'")
    assert await page.locator(".case").count() == 0
    await click(page, ".emotion-tab[data-name='pleasure']")
    await page.wait_for_function("document.body.dataset.session === 'pleasure'")
    assert await page.locator(".case").count() == 1

    # save as a named design
    await page.fill("#save-name", "my smile")
    genes = await page.get_attribute("#selected-genes", "data-genes")
    await click(page, "#save", expect_op="save")
    assert ",".join(map(str, studio.store.load("my_smile").genes.values)) == genes
    assert studio.console == []


async def test_the_motion_plays_only_on_the_open_body(studio: Studio) -> None:
    page = studio.page
    assert await page.is_disabled("#play")
    await click(page, "#open-body", expect_op="play")
    await page.wait_for_function(
        "document.querySelector('#body-status').dataset.open === 'true' && "
        "document.querySelector('#body-status').dataset.playing === ''",
        timeout=15_000,
    )
    start = studio.body.state()
    await click(page, ".gene-editor[data-gene='9'] .up")  # some upper-joint swing
    await click(page, ".gene-editor[data-gene='9'] .up")
    body = await click(page, "#play", expect_op="play")
    assert body is not None and body["ok"], body
    lowest = start["upper_joint_deg"]
    async with asyncio.timeout(15):
        while True:
            await asyncio.sleep(0.05)
            lowest = min(lowest, studio.body.state()["upper_joint_deg"])
            if studio.body.scheduler.current is None:
                break
    end = studio.body.state()
    assert lowest < start["upper_joint_deg"] - 3  # it swung
    assert end["upper_joint_deg"] == pytest.approx(start["upper_joint_deg"], abs=2.0)  # and came back
    assert end["lower_joint_deg"] == pytest.approx(start["lower_joint_deg"], abs=2.0)
    await click(page, "#close-body", expect_op="play")
    await page.wait_for_function("document.querySelector('#body-status').dataset.open === 'false'")
    assert studio.console == []
    body = await page.evaluate(
        "fetch('api/session/pleasure/play', {method: 'POST', body: JSON.stringify({genes: [5,5,5,5,5,5,5,5,5,5]})})"
        ".then(r => r.json())"
    )
    assert body["ok"] is False and "not open" in body["error"]


def _numbers(svg: str) -> list[float]:
    return [float(x) for x in re.findall(r"-?\d+(?:\.\d+)?", svg)]


async def test_the_page_draws_the_python_face_and_figure(studio: Studio) -> None:
    page = studio.page
    rng = np.random.default_rng(3)
    for genes in [[5] * 10, [0] * 10, [10] * 10, *rng.integers(0, 11, (5, 10)).tolist()]:
        for frame in ("a", "b", "c"):
            js = await page.evaluate("([g, f]) => window.studio.faceSvg(g, {frame: f})", [genes, frame])
            py = face_svg(genes, frame=frame)
            assert _numbers(js) == pytest.approx(_numbers(py), abs=0.006), (genes, frame)
        for lower, upper in ((0, 0), (30, 90), (12.5, 47.0)):
            model = await page.evaluate("([l, u, g]) => window.studio.bodyModel(l, u, g)", [lower, upper, genes])
            ours = body_model(lower, upper, genes)
            assert len(model["vertices"]) == ours.vertex_count == 122 and len(model["lines"]) == 32
            assert np.allclose(model["vertices"], ours.vertices, atol=1e-9)
            assert [tuple(line) for line in model["lines"]] == list(ours.lines)
    # drag to rotate the figure
    box = await page.locator("#figure").bounding_box()
    assert box is not None
    x, y = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    await page.mouse.move(x, y)
    await page.mouse.down()
    await page.mouse.move(x + 60, y + 20, steps=5)
    await page.mouse.up()
    view = await page.evaluate("({...window.studio.view})")
    assert view["yaw"] == pytest.approx(35 + 30) and view["pitch"] == pytest.approx(20 + 10)
    # the figure animates the candidate's joint genes
    await click(page, ".gene-editor[data-gene='7'] .up")
    await click(page, ".gene-editor[data-gene='9'] .up")
    poses = set()
    for _ in range(20):
        poses.add(tuple(await page.evaluate("window.studio.pose()")))
        await asyncio.sleep(0.05)
    assert len(poses) > 3
    assert studio.console == []


class PageUI:
    """The simulated person's operations as clicks on the studio page."""

    def __init__(self, page: Page) -> None:
        self.page = page

    async def evolve(self) -> None:
        await click(self.page, "#evolve", expect_op="evolve")

    async def pairs(self) -> list[tuple[study.Shown, study.Shown | None]]:
        rows = await self.page.evaluate(
            "[...document.querySelectorAll('.pair')].map(r => [...r.querySelectorAll('.tile')].map(t => "
            "t.dataset.genes ? [t.dataset.genes, t.dataset.score, t.dataset.estimate] : null))"
        )

        def shown(cell: list[str] | None) -> study.Shown | None:
            if cell is None:
                return None
            genes, score, estimate = cell
            return study.Shown(
                tuple(int(v) for v in genes.split(",")),
                study.default_score(float(score) if score else None, float(estimate) if estimate else None),
            )

        out = []
        for parent, child in rows:
            p = shown(parent)
            assert p is not None
            out.append((p, shown(child)))
        return out

    async def pick(self, pair: int, side: str) -> None:
        await click(self.page, f"input.pick[data-pair='{pair}'][data-side='{side}']", expect_op="pick")

    async def select(self) -> None:
        await click(self.page, "#select", expect_op="select")

    async def reset(self) -> None:
        await click(self.page, "#reset", expect_op="reset")

    async def _score_and_add(self, score: float) -> None:
        shown = float(await self.page.text_content("#score-value") or "nan")
        steps = round((score - shown) / 0.5)
        for _ in range(abs(steps)):
            await click(self.page, "#score-up" if steps > 0 else "#score-down")
        assert float(await self.page.text_content("#score-value") or "nan") == score
        body = await click(self.page, "#add-case", expect_op="add_case")
        assert body is not None and body["ok"], body

    async def add_case(self, pair: int, side: str, score: float) -> None:
        await click(self.page, f".tile[data-pair='{pair}'][data-side='{side}']")
        await self._score_and_add(score)

    async def add_genes(self, genes: tuple[int, ...], score: float) -> None:
        await click(self.page, f".suggestion[data-genes='{','.join(map(str, genes))}']")
        await self._score_and_add(score)

    async def fast_forward(self) -> None:
        await click(self.page, "#fast-forward", expect_op="fast_forward")

    async def suggestions(self) -> list[study.Shown]:
        found = await self.page.evaluate(
            "[...document.querySelectorAll('.suggestion')].map(s => [s.dataset.genes, s.dataset.estimate])"
        )
        return [study.Shown(tuple(int(v) for v in g.split(",")), study.default_score(None, float(e))) for g, e in found]

    async def progress(self) -> tuple[int, int]:
        generation = int(await self.page.get_attribute("body", "data-generation") or "0")
        return generation, await self.page.locator(".case").count()


async def test_simulated_users_reach_the_same_result_through_the_page_as_through_the_api(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(study, "CAP_S", 200.0)  # bounded: both ways stop at the same user time
    assert study.FORWARD == 10  # the page's Fast-forward button runs 10 generations
    seed = study.TUNING_SEED
    opened: list[tuple[web.AppRunner, Page]] = []
    async with async_playwright() as p:
        browser = await p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)

        async def page_ui(session_seed: int) -> study.DesignUI:
            """A fresh studio seeded like the engine run, and a page on it."""
            work = tmp_path / f"studio{len(opened)}"
            root = web.Application()
            root.add_subapp(
                "/design/", create_studio_app(store=DesignStore(work / "store"), work_dir=work, seed=session_seed)
            )
            runner = web.AppRunner(root, shutdown_timeout=0.2)
            await runner.setup()
            await web.TCPSite(runner, "127.0.0.1", 0).start()
            page = await browser.new_page(viewport={"width": 1400, "height": 1000})
            opened.append((runner, page))
            await page.goto(f"http://127.0.0.1:{runner.addresses[0][1]}/design/")
            await page.wait_for_selector("body[data-ready=true]")
            return PageUI(page)

        try:
            for user in study.make_users(study.MODELS[0], 2, seed):
                api_runs = await study.both_arms(user, 0, seed)
                page_runs = await study.both_arms(user, 0, seed, make_ui=page_ui)
                for a, b in zip(api_runs, page_runs, strict=True):
                    assert a.method == b.method
                    assert (b.seconds, b.actions, b.looks, b.kept, b.censored) == (
                        a.seconds,
                        a.actions,
                        a.looks,
                        a.kept,
                        a.censored,
                    ), (user.user, a.method)
                    assert b.quality == pytest.approx(a.quality)
                    assert (b.generations, b.cases) == (a.generations, a.cases)
        finally:
            for runner, page in opened:
                await page.close()
                await runner.cleanup()
            await browser.close()
