"""`babi model download cn` (or zh): the official small Chinese model, pinned to the md5 and
size Alpha Cephei lists. No Chinese model reaches this machine, so the path is tested
against a model list and a zip served on 127.0.0.1."""

from __future__ import annotations

import asyncio
import hashlib
import json
from pathlib import Path

import pytest

from babi.errors import ModelError
from babi.voice import download, model

from .test_download import FILES, Server, server, zip_bytes

__all__ = ["server"]

CN = model.spec_for("zh")


def publish(srv: Server, archive: bytes, *, md5: str, size: int) -> str:
    entry = {"name": CN.name, "lang": "cn", "url": f"{srv.url}/models/{CN.name}.zip", "md5": md5, "size": size}
    srv.routes["/models/model-list.json"] = (200, json.dumps([entry]).encode())
    srv.routes[f"/models/{CN.name}.zip"] = (200, archive)
    return f"{srv.url}/models/model-list.json"


def test_zh_is_the_official_small_chinese_model() -> None:
    assert model.spec_for("cn") is CN
    assert (CN.name, CN.md5, CN.size) == ("vosk-model-small-cn-0.22", "d1a8e82933dcc7632667c036b0bb3dbb", 43898754)
    assert model.installed_path("zh", Path("/m")) == Path("/m/vosk-model-small-cn-0.22")
    if not model.is_model_dir(model.installed_path("zh")):  # none can be fetched here
        with pytest.raises(ModelError, match="babi model download zh"):
            model.resolve_model_path(None, "zh")


async def test_a_zip_that_is_not_the_official_one_is_refused_even_if_the_list_agrees(
    server: Server, tmp_path: Path
) -> None:
    archive = zip_bytes(f"{CN.name}/", FILES)
    list_url = publish(server, archive, md5=hashlib.md5(archive).hexdigest(), size=len(archive))
    with pytest.raises(ModelError, match="babi knows the official one as size 43898754, md5 d1a8e829"):
        await asyncio.to_thread(
            download.download, "cn", source="official", root=tmp_path, list_url=list_url, progress=False
        )
    assert not (tmp_path / CN.name).exists()
    assert f"/models/{CN.name}.zip" in server.hits


async def test_no_maven_copy_exists_for_chinese(server: Server, tmp_path: Path) -> None:
    with pytest.raises(ModelError, match="cannot fetch the vosk model list|is not in the vosk model list|HTTP 404"):
        await asyncio.to_thread(
            download.download, "zh", root=tmp_path, list_url=f"{server.url}/nothing.json", progress=False
        )
