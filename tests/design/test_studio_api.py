"""The studio's HTTP API on a real server on 127.0.0.1, mounted as the daemon's web server does."""

from __future__ import annotations

import asyncio
import json
from collections.abc import AsyncIterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import aiohttp
import numpy as np
import pytest
from aiohttp import web

from babi.design.autosearch import SearchConfig
from babi.design.session import DesignSession
from babi.design.store import Design, DesignStore
from babi.design.studio import EmulatorBody, create_studio_app
from babi.design.studio.serve import check_loopback, standalone_app
from babi.errors import ConfigError


@dataclass
class Bench:
    base: str
    http: aiohttp.ClientSession
    body: EmulatorBody
    store: DesignStore
    work: Path
    saved: list[Design] = field(default_factory=list)

    async def get(self, path: str) -> dict[str, Any]:
        async with self.http.get(self.base + path) as response:
            return await response.json()

    async def op(self, op_name: str, session: str = "pleasure", *, status: int = 200, **args: Any) -> dict[str, Any]:
        async with self.http.post(f"{self.base}api/session/{session}/{op_name}", json=args) as response:
            body = await response.json()
            assert response.status == status, body
            return body


async def serve(app: web.Application) -> tuple[web.AppRunner, int]:
    runner = web.AppRunner(app, shutdown_timeout=0.5)
    await runner.setup()
    site = web.TCPSite(runner, "127.0.0.1", 0)
    await site.start()
    return runner, site._server.sockets[0].getsockname()[1]  # type: ignore[union-attr]


@pytest.fixture
async def bench(tmp_path: Path) -> AsyncIterator[Bench]:
    store = DesignStore(tmp_path / "store")
    saved: list[Design] = []
    async with EmulatorBody() as body:
        root = web.Application()
        studio = create_studio_app(
            store=store,
            body=body,
            work_dir=tmp_path / "work",
            seed=11,
            on_saved=saved.append,
            search=SearchConfig(pace_s=0.02, resume_after_s=None),
        )
        root.add_subapp("/design/", studio)
        runner, port = await serve(root)
        try:
            async with aiohttp.ClientSession() as http:
                yield Bench(f"http://127.0.0.1:{port}/design/", http, body, store, tmp_path / "work", saved)
        finally:
            await runner.cleanup()


async def until(predicate, *, timeout: float = 5.0) -> None:  # type: ignore[no-untyped-def]
    async with asyncio.timeout(timeout):
        while not await predicate():
            await asyncio.sleep(0.02)


async def test_the_page_and_its_assets_are_served_from_the_package(bench: Bench) -> None:
    async with bench.http.get(bench.base) as response:
        page = await response.text()
        assert response.status == 200 and "babi design studio" in page
    for asset in ("studio.js", "face.js", "wireframe.js", "studio.css"):
        async with bench.http.get(f"{bench.base}static/{asset}") as response:
            assert response.status == 200, asset
    assert "http" not in page.replace("http-equiv", "")  # nothing from elsewhere (no CDN)


async def test_the_thesis_operations_through_the_api(bench: Bench) -> None:
    state = await bench.get("api/session/pleasure")
    assert state["ok"] and len(state["pairs"]) == 10 and state["pairs"][0]["child"] is None
    assert state["search"]["state"] == "off" and state["emotions"] == ["pleasure", "sadness", "anger", "surprise"]

    state = await bench.op("evolve")
    child0 = state["pairs"][0]["child"]["genes"]
    state = await bench.op("pick", pair=0, side="child")
    assert state["pairs"][0]["pick"] == "child"
    state = await bench.op("select")
    assert state["pairs"][0]["parent"]["genes"] == child0 and state["generation"] == 1
    assert state["result"][0] == ["child", "user"]

    state = await bench.op("add_case", pair=3, side="parent", score=8)
    assert [c["score"] for c in state["cases"]] == [8.0]
    state = await bench.op("edit", pair=1, side="parent", genes=[1, 2, 3, 4, 5, 6, 7, 8, 9, 10], score=2)
    assert state["pairs"][1]["parent"]["genes"] == list(range(1, 11)) and len(state["cases"]) == 2
    state = await bench.op("score", pair=2, side="parent", score=6.5)
    assert state["pairs"][2]["parent"]["score"] == 6.5
    state = await bench.op("rescore_case", index=1, score=3)
    assert state["cases"][1]["score"] == 3.0
    state = await bench.op("remove_case", index=1)
    assert len(state["cases"]) == 1

    state = await bench.op("fast_forward", generations=5)
    assert state["result"] == 5 and state["search"]["generations"] == 5
    assert state["suggestions"], "the search suggests what it found"
    suggestion = state["suggestions"][0]
    state = await bench.op("add_case", genes=suggestion["genes"], score=9)
    assert state["cases"][-1]["genes"] == suggestion["genes"]

    before = [p["parent"]["genes"] for p in state["pairs"]]
    state = await bench.op("reset")
    assert [p["parent"]["genes"] for p in state["pairs"]] != before and len(state["cases"]) == 2

    # the session log replays to the same population
    log = next((bench.work / "sessions").glob("pleasure-*.jsonl"))
    replayed = DesignSession.replay(log)
    assert [list(map(int, np.rint(x))) for x in replayed.parents] == [p["parent"]["genes"] for p in state["pairs"]]


async def test_the_automatic_search_runs_and_yields_through_the_api(bench: Bench) -> None:
    await bench.op("add_case", genes=[8, 2, 7, 3, 9, 1, 4, 6, 5, 5], score=9)
    state = await bench.op("search", on=True)
    assert state["search"]["state"] == "running"

    async def ran() -> bool:
        return (await bench.get("api/session/pleasure"))["search"]["generations"] >= 5

    await until(ran)
    state = await bench.op("score", pair=0, side="parent", score=4)
    assert state["search"]["state"] == "yielded"
    taken = state["search"]["generations"]
    await asyncio.sleep(0.3)
    assert (await bench.get("api/session/pleasure"))["search"]["generations"] == taken
    state = await bench.op("search", on=False)
    assert state["search"]["state"] == "off"


async def test_one_session_per_emotion(bench: Bench) -> None:
    await bench.op("evolve", session="sadness")
    happy = await bench.get("api/session/pleasure")
    sad = await bench.get("api/session/sadness")
    assert sad["pairs"][0]["child"] is not None and happy["pairs"][0]["child"] is None
    assert sad["sessions"] == ["pleasure", "sadness"]
    state = await bench.op("add_case", session="sadness", pair=0, side="child", score=7)
    assert (bench.work / "cases" / "sadness.json").is_file()
    assert (
        not (bench.work / "cases" / "pleasure.json").exists()
        or not json.loads((bench.work / "cases" / "pleasure.json").read_text())["cases"]
    )
    assert len(state["cases"]) == 1


async def test_saving_a_design_stores_it_and_tells_the_daemon(bench: Bench) -> None:
    state = await bench.op("save", genes=[6, 8, 7, 3, 10, 6, 8, 4, 9, 6], name="Big Smile", description="mine")
    assert state["result"] == {"name": "big_smile", "genes": [6, 8, 7, 3, 10, 6, 8, 4, 9, 6]}
    assert bench.store.load("big_smile").genes.values == (6, 8, 7, 3, 10, 6, 8, 4, 9, 6)
    assert [d.name for d in bench.saved] == ["big_smile"]
    state = await bench.op("save", genes=[1] * 10)  # the session's own name by default
    assert state["result"]["name"] == "pleasure" and bench.store.load("pleasure").genes.values == (1,) * 10
    assert "big_smile" in state["saved"]


@pytest.mark.parametrize(
    ("op", "args", "message"),
    [
        ("jump", {}, "unknown operation 'jump'"),
        ("pick", {"pair": 0, "side": "child"}, "evolve first"),
        ("add_case", {"pair": 0, "side": "parent"}, "missing field 'score'"),
        ("add_case", {"pair": 0, "side": "parent", "score": 11}, "'score' must be from 0 to 10"),
        ("add_case", {"pair": 0, "side": "left", "score": 1}, "'side' must be 'parent' or 'child'"),
        ("add_case", {"pair": 10, "side": "parent", "score": 1}, "pairs are 0..9"),
        ("add_case", {"genes": [1, 2, 3], "score": 1}, "field 'genes'"),
        ("edit", {"pair": 0, "side": "parent", "genes": [0] * 9 + [12]}, "p10"),
        ("rescore_case", {"index": 4, "score": 1}, "no case 4"),
        ("fast_forward", {"generations": 5000}, "'generations' must be a whole number 1..200"),
        ("search", {"on": "yes"}, "'on' must be true or false"),
        ("save", {"genes": [1] * 10, "name": "../../etc"}, "design name"),
        ("play", {"genes": [5] * 10}, "not open"),
        ("play", {"motion": "dance"}, "'open' or 'close'"),
    ],
)
async def test_bad_requests_are_400_naming_the_field_and_change_nothing(
    bench: Bench, op: str, args: dict[str, Any], message: str
) -> None:
    before = await bench.get("api/session/pleasure")
    body = await bench.op(op, status=400, **args)
    assert body["ok"] is False and message in body["error"]
    after = await bench.get("api/session/pleasure")
    for key in ("pairs", "cases", "generation", "search"):
        assert after[key] == before[key]


async def test_garbage_bodies_and_names_are_clear_errors(bench: Bench) -> None:
    async with bench.http.post(f"{bench.base}api/session/pleasure/evolve", data=b"{not json") as r:
        assert r.status == 400 and "not a JSON request" in (await r.json())["error"]
    async with bench.http.post(f"{bench.base}api/session/pleasure/evolve", data=b"[1, 2]") as r:
        assert r.status == 400 and "JSON object" in (await r.json())["error"]
    async with bench.http.post(f"{bench.base}api/session/pleasure/evolve", data=b"[" * 20_000) as r:
        assert r.status == 400 and "nested too deeply" in (await r.json())["error"]
    async with bench.http.post(
        f"{bench.base}api/session/pleasure/score", data=b'{"pair": 0, "score": 1' + b"0" * 5000 + b"}"
    ) as r:
        assert r.status == 400 and "digits" in (await r.json())["error"]
    async with bench.http.post(f"{bench.base}api/session/pleasure/evolve", data=b"x" * 100_000) as r:
        assert r.status == 413
    async with bench.http.get(f"{bench.base}api/session/..%2F..%2Fetc") as r:
        assert r.status in (400, 404)
    async with bench.http.get(f"{bench.base}api/preview?genes=1,2") as r:
        assert r.status == 400 and "genes" in (await r.json())["error"]
    assert (await bench.get("api/session/pleasure"))["ok"]  # the studio lives on


async def test_motions_play_on_the_body_only_when_it_is_open(bench: Bench) -> None:
    genes = [5, 5, 5, 5, 5, 5, 9, 8, 9, 8]
    body = await bench.op("play", genes=genes, status=400)
    assert "not open" in body["error"]
    assert bench.body.state()["form"] == "closed"  # refused: nothing moved
    await bench.op("play", motion="open")
    busy = await bench.op("play", genes=genes, status=400)
    assert "busy" in busy["error"]

    async def opened() -> bool:
        s = await bench.get("api/session/pleasure")
        return s["body"]["open"] and s["body"]["playing"] is None

    await until(opened, timeout=10)
    start = bench.body.state()
    await bench.op("play", genes=genes)
    await asyncio.sleep(0.4)
    moving = bench.body.state()
    assert moving["upper_joint_deg"] < start["upper_joint_deg"] - 5  # it swings
    await until(opened, timeout=10)
    end = bench.body.state()
    assert end["upper_joint_deg"] == pytest.approx(start["upper_joint_deg"], abs=2.0)
    assert end["lower_joint_deg"] == pytest.approx(start["lower_joint_deg"], abs=2.0)


async def test_preview_gives_the_motion_as_poses(bench: Bench) -> None:
    preview = await bench.get("api/preview?genes=5,5,5,5,5,5,10,10,10,10")
    uppers = [f[2] for f in preview["frames"]]
    assert min(uppers) == pytest.approx(45.0, abs=0.01) and uppers[-1] == pytest.approx(90.0)
    assert preview["pose"] == pytest.approx([15.0, 45.0])


async def test_the_event_stream_follows_the_search(bench: Bench) -> None:
    await bench.op("add_case", genes=[8, 2, 7, 3, 9, 1, 4, 6, 5, 5], score=9)
    async with bench.http.ws_connect(f"{bench.base}api/session/pleasure/events") as ws:
        first = await ws.receive_json(timeout=5)
        assert first["type"] == "state" and first["search"]["state"] == "off"
        await ws.send_str("hello?")
        await bench.op("search", on=True)
        seen: list[int] = []
        async with asyncio.timeout(5):
            while len(seen) < 3 or seen[-1] < 3:
                message = await ws.receive_json()
                if message["type"] == "error":
                    assert "only sends" in message["error"]
                    continue
                seen.append(message["search"]["generations"])
        assert seen == sorted(seen) and seen[-1] >= 3
        await bench.op("search", on=False)


async def test_the_standalone_server_refuses_other_origins_and_other_hosts(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="loopback only"):
        check_loopback("0.0.0.0")
    check_loopback("127.0.0.1")
    check_loopback("::1")
    async with EmulatorBody() as body:
        runner, port = await serve(standalone_app(DesignStore(tmp_path / "s"), body, work_dir=tmp_path / "w"))
        try:
            base = f"http://127.0.0.1:{port}"
            async with aiohttp.ClientSession() as http:
                async with http.get(base + "/", allow_redirects=False) as r:
                    assert r.status == 302 and r.headers["Location"] == "/design/"
                async with http.post(
                    base + "/design/api/session/pleasure/evolve", json={}, headers={"Origin": "http://evil.example"}
                ) as r:
                    assert r.status == 403
                async with http.post(
                    base + "/design/api/session/pleasure/evolve", json={}, headers={"Origin": base}
                ) as r:
                    assert r.status == 200
        finally:
            await runner.cleanup()
