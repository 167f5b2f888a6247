"""Model management against real HTTP servers on 127.0.0.1 (official list and Maven layouts)."""

from __future__ import annotations

import asyncio
import hashlib
import io
import json
import subprocess
import zipfile
from collections.abc import AsyncIterator
from pathlib import Path

import pytest
from aiohttp import web

from babi.cli import main as cli_main
from babi.errors import ModelError
from babi.voice import download, model
from babi.voice.model import MavenArtifact, ModelSpec

FILES = {
    "am/final.mdl": b"acoustic model " * 1000,
    "conf/model.conf": b"--min-active=200\n",
    "graph/Gr.fst": b"grammar fst" * 500,
    "ivector/final.ie": b"ivector",
}


def blob(data: bytes) -> str:
    return hashlib.sha1(b"blob %d\0" % len(data) + data).hexdigest()


def zip_bytes(prefix: str, files: dict[str, bytes], extra: dict[str, bytes] | None = None) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as z:
        for rel, data in files.items():
            z.writestr(f"{prefix}{rel}", data)
        for name, data in (extra or {}).items():
            z.writestr(name, data)
    return buf.getvalue()


SPEC = ModelSpec(
    lang="xx",
    name="vosk-model-test-0.1",
    maven=MavenArtifact("org.example", "vosk-model-xx", "1.0", "assets/model-xx"),
    blob_hashes={rel: blob(FILES[rel]) for rel in ("am/final.mdl", "graph/Gr.fst")},
)


class Server:
    def __init__(self) -> None:
        self.routes: dict[str, tuple[int, bytes]] = {}
        self.hits: list[str] = []
        self.url = ""

    async def handle(self, request: web.Request) -> web.Response:
        self.hits.append(request.path)
        status, body = self.routes.get(request.path, (404, b"not found"))
        return web.Response(status=status, body=body)


@pytest.fixture
async def server() -> AsyncIterator[Server]:
    srv = Server()
    app = web.Application()
    app.router.add_route("GET", "/{tail:.*}", srv.handle)
    runner = web.AppRunner(app)
    await runner.setup()
    site = web.TCPSite(runner, "127.0.0.1", 0)
    await site.start()
    port = site._server.sockets[0].getsockname()[1]  # type: ignore[union-attr]
    srv.url = f"http://127.0.0.1:{port}"
    try:
        yield srv
    finally:
        await runner.cleanup()


def publish_official(srv: Server, archive: bytes, *, md5: str | None = None, size: int | None = None) -> str:
    entry = {
        "name": SPEC.name,
        "lang": "xx",
        "type": "small",
        "obsolete": "false",
        "url": f"{srv.url}/models/{SPEC.name}.zip",
        "md5": md5 or hashlib.md5(archive).hexdigest(),
        "size": size if size is not None else len(archive),
    }
    srv.routes["/models/model-list.json"] = (200, json.dumps([{"name": "other"}, entry]).encode())
    srv.routes[f"/models/{SPEC.name}.zip"] = (200, archive)
    return f"{srv.url}/models/model-list.json"


def publish_maven(srv: Server, aar: bytes) -> str:
    path = "/maven2/org/example/vosk-model-xx/1.0/vosk-model-xx-1.0.aar"
    srv.routes[path] = (200, aar)
    return f"{srv.url}/maven2"


async def test_official_download_checks_md5_and_unpacks(server: Server, tmp_path: Path) -> None:
    list_url = publish_official(server, zip_bytes(f"{SPEC.name}/", FILES))
    path = await asyncio.to_thread(download.download_official, SPEC, tmp_path, list_url=list_url, progress=False)
    assert path == tmp_path / SPEC.name
    for rel, data in FILES.items():
        assert (path / rel).read_bytes() == data
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".download-")]


@pytest.mark.parametrize("bad", ["md5", "size"])
async def test_official_download_refuses_a_corrupt_archive_and_keeps_the_old_model(
    server: Server, tmp_path: Path, bad: str
) -> None:
    archive = zip_bytes(f"{SPEC.name}/", FILES)
    old = tmp_path / SPEC.name / "am"
    old.mkdir(parents=True)
    (old / "final.mdl").write_bytes(b"old")
    kwargs = {"md5": "0" * 32} if bad == "md5" else {"size": len(archive) + 1}
    list_url = publish_official(server, archive, **kwargs)
    with pytest.raises(ModelError, match=bad):
        await asyncio.to_thread(download.download_official, SPEC, tmp_path, list_url=list_url, progress=False)
    assert (old / "final.mdl").read_bytes() == b"old"


async def test_official_download_rejects_path_traversal(server: Server, tmp_path: Path) -> None:
    archive = zip_bytes(f"{SPEC.name}/", FILES, extra={f"{SPEC.name}/../../evil": b"x"})
    list_url = publish_official(server, archive)
    with pytest.raises(ModelError, match="unsafe path"):
        await asyncio.to_thread(download.download_official, SPEC, tmp_path / "root", list_url=list_url, progress=False)
    assert not (tmp_path / "evil").exists()


async def test_official_list_without_the_model_names_it(server: Server, tmp_path: Path) -> None:
    server.routes["/list.json"] = (200, b'[{"name": "vosk-model-other"}]')
    with pytest.raises(ModelError, match=SPEC.name):
        await asyncio.to_thread(
            download.download_official, SPEC, tmp_path, list_url=f"{server.url}/list.json", progress=False
        )


async def test_maven_download_verifies_blob_hashes(server: Server, tmp_path: Path) -> None:
    repo = publish_maven(server, zip_bytes("assets/model-xx/", FILES, extra={"AndroidManifest.xml": b"<m/>"}))
    path = await asyncio.to_thread(download.download_maven, SPEC, tmp_path, repo=repo, progress=False, use_mvn=False)
    assert (path / "graph/Gr.fst").read_bytes() == FILES["graph/Gr.fst"]
    assert not (path / "AndroidManifest.xml").exists()


async def test_maven_download_with_a_wrong_file_installs_nothing(server: Server, tmp_path: Path) -> None:
    tampered = dict(FILES, **{"graph/Gr.fst": b"tampered"})
    repo = publish_maven(server, zip_bytes("assets/model-xx/", tampered))
    with pytest.raises(ModelError, match="graph/Gr.fst has git blob hash"):
        await asyncio.to_thread(download.download_maven, SPEC, tmp_path, repo=repo, progress=False, use_mvn=False)
    assert not (tmp_path / SPEC.name).exists()


async def test_maven_package_with_an_empty_model_folder_is_refused(server: Server, tmp_path: Path) -> None:
    # What vosk-model-en 0.3.75 on Maven Central looks like: README and uuid only.
    repo = publish_maven(server, zip_bytes("assets/model-xx/", {"README": b"x", "uuid": b"y"}))
    with pytest.raises(ModelError, match="holds no vosk model"):
        await asyncio.to_thread(download.download_maven, SPEC, tmp_path, repo=repo, progress=False, use_mvn=False)


async def test_auto_falls_back_to_maven_when_the_official_site_fails(
    server: Server, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setitem(model.KNOWN_MODELS, "xx", SPEC)
    repo = publish_maven(server, zip_bytes("assets/model-xx/", FILES))
    path = await asyncio.to_thread(
        download.download, "xx", root=tmp_path, progress=False, list_url=f"{server.url}/missing.json", maven_repo=repo
    )
    assert "/missing.json" in server.hits and any(h.endswith(".aar") for h in server.hits)
    assert model.is_model_dir(path)


def test_git_blob_hash_matches_git(tmp_path: Path) -> None:
    f = tmp_path / "x.bin"
    f.write_bytes(b"\x00\x01 some bytes \xff" * 1000)
    git = subprocess.run(["git", "hash-object", str(f)], capture_output=True, text=True, check=True).stdout.strip()
    assert download.git_blob_sha1(f) == git


def test_resolution_order_and_errors(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("BABI_MODELS_DIR", str(tmp_path / "models"))
    monkeypatch.delenv("BABI_VOSK_MODEL", raising=False)
    with pytest.raises(ModelError, match="run `babi model download en`"):
        model.resolve_model_path(None, "en")
    good = tmp_path / "good"
    for rel, data in FILES.items():
        (good / rel).parent.mkdir(parents=True, exist_ok=True)
        (good / rel).write_bytes(data)
    monkeypatch.setenv("BABI_VOSK_MODEL", str(tmp_path / "nowhere"))
    with pytest.raises(ModelError, match=r"\$BABI_VOSK_MODEL points to .*nowhere"):
        model.resolve_model_path(None, "en")
    assert model.resolve_model_path(good, "en") == good
    with pytest.raises(ModelError, match="asr.model_path points to"):
        model.resolve_model_path(tmp_path, "en")
    monkeypatch.setenv("BABI_VOSK_MODEL", str(good))
    assert model.resolve_model_path(None, "en") == good


def test_cli_model_path_prints_the_fix(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture
) -> None:
    monkeypatch.setenv("BABI_MODELS_DIR", str(tmp_path))
    monkeypatch.delenv("BABI_VOSK_MODEL", raising=False)
    assert cli_main(["model", "path"]) == 1
    assert "babi model download en" in capsys.readouterr().err
    assert cli_main(["model", "list"]) == 0
    out = capsys.readouterr().out
    assert "vosk-model-small-en-us-0.15" in out and "not installed" in out
    assert cli_main(["model", "download", "zz"]) == 1
    assert "no vosk model known for language 'zz'" in capsys.readouterr().err


def test_installed_model_is_the_real_small_english_model(model_path: Path) -> None:
    download.verify_blob_hashes(model_path, model.KNOWN_MODELS["en"].blob_hashes)
