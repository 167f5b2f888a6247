"""The emulator behind a real pseudo-terminal, driven through pyserial-asyncio."""

from __future__ import annotations

import asyncio
import os
import signal
import sys
import time
from pathlib import Path

import pytest
import serial_asyncio

from babi.errors import ConfigError
from babi.protocol import MotorCode
from firmware_emulator.emulator import Emulator
from firmware_emulator.framelog import read_log
from firmware_emulator.pty_server import PtyServer, serve_pty

REPO = Path(__file__).resolve().parents[2]


async def wait_for(predicate, timeout: float = 5.0) -> None:
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            raise AssertionError("condition not met in time")
        await asyncio.sleep(0.01)


async def start_process(*args: str) -> tuple[asyncio.subprocess.Process, str]:
    process = await asyncio.create_subprocess_exec(
        sys.executable,
        "-m",
        *args,
        cwd=REPO,
        stdout=asyncio.subprocess.PIPE,
        stderr=asyncio.subprocess.PIPE,
    )
    assert process.stdout is not None
    try:
        line = await asyncio.wait_for(process.stdout.readline(), 15.0)
    except BaseException:
        process.kill()
        await process.wait()
        raise
    assert line.startswith(b"pty: "), line
    return process, line.decode().split(" ", 1)[1].strip()


async def stop_process(process: asyncio.subprocess.Process) -> tuple[int, str]:
    process.send_signal(signal.SIGTERM)
    _, err = await asyncio.wait_for(process.communicate(), 20.0)
    return process.returncode, err.decode()


async def test_module_on_a_pty_logs_every_frame_and_discarded_run(tmp_path: Path) -> None:
    log_path = tmp_path / "frames.jsonl"
    link = tmp_path / "babi-tty"
    picture = tmp_path / "run.png"
    process, path = await start_process(
        "firmware_emulator", "--pty", "--log", str(log_path), "--link", str(link), "--render", str(picture)
    )
    try:
        assert path.startswith("/dev/pts/")
        assert link.is_symlink() and os.readlink(link) == path
        _reader, writer = await serial_asyncio.open_serial_connection(url=str(link), baudrate=9600)
        sent_at = time.monotonic()
        writer.write(b"00002+")
        await writer.drain()
        await wait_for(lambda: log_path.exists() and len(log_path.read_text().splitlines()) >= 1)
        writer.write(b"xx00002+\n")
        writer.write(b"012")  # a frame split over two writes
        await writer.drain()
        await asyncio.sleep(0.05)
        writer.write(b"00+")
        await writer.drain()
        await wait_for(lambda: len(log_path.read_text().splitlines()) >= 3)
        writer.write(b"00000+")
        await writer.drain()
        await wait_for(lambda: len(log_path.read_text().splitlines()) >= 4)
        writer.close()
        done_at = time.monotonic()
    finally:
        code, err = await stop_process(process)
    assert code == 0, err
    records = read_log(log_path)
    assert [r.get("code", r.get("malformed")) for r in records] == ["00002+", "xx00002+", "01200+", "00000+"]
    monos = [r["mono"] for r in records]
    assert monos == sorted(monos)
    assert sent_at - 0.01 <= monos[0] <= monos[-1] <= done_at + 0.01  # same monotonic clock across processes
    assert records[0]["t"] >= 0 and records[-1]["t"] == pytest.approx(
        records[-1]["mono"] - records[0]["mono"] + records[0]["t"]
    )
    assert records[2]["state"]["motors"] == MotorCode.parse("01200+").as_dict()  # state just after the frame
    assert records[2]["state"]["upper_joint_deg"] > 0
    assert "1 discarded runs" in err and "3 frames" in err
    assert not link.exists()
    assert picture.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


async def test_echo_to_the_link_works_like_a_shell_user(tmp_path: Path) -> None:
    log_path = tmp_path / "frames.jsonl"
    link = tmp_path / "tty"
    process, _ = await start_process("firmware_emulator", "--pty", "--log", str(log_path), "--link", str(link))
    try:
        shell = await asyncio.create_subprocess_shell(f"echo 01100+ > {link}")
        assert await shell.wait() == 0
        await wait_for(lambda: log_path.exists() and log_path.read_text().strip() != "")
    finally:
        code, err = await stop_process(process)
    assert code == 0, err
    assert [r["code"] for r in read_log(log_path)] == ["01100+"]


async def test_babi_emulator_command_serves_the_same_way(tmp_path: Path) -> None:
    log_path = tmp_path / "frames.jsonl"
    process, path = await start_process("babi", "emulator", "--pty", "--log", str(log_path), "--watchdog", "0")
    try:
        _, writer = await serial_asyncio.open_serial_connection(url=path, baudrate=9600)
        writer.write(b"10000+")
        await writer.drain()
        await wait_for(lambda: log_path.exists() and log_path.read_text().strip() != "")
        writer.close()
    finally:
        code, err = await stop_process(process)
    assert code == 0, err
    assert read_log(log_path)[0]["code"] == "10000+"


async def test_in_process_server_survives_the_client_closing_and_reopening() -> None:
    emu = Emulator(start_time=time.monotonic(), watchdog_s=0.3)
    async with PtyServer(emu) as server:
        assert server.path is not None
        for code in (b"02200+", b"00020+"):
            _, writer = await serial_asyncio.open_serial_connection(url=server.path, baudrate=9600)
            writer.write(code)
            await writer.drain()
            await wait_for(lambda c=code: emu.motors == MotorCode.parse(c.decode()))
            writer.close()
            await asyncio.sleep(0.05)  # the port is closed now; the master must not see EIO
        # Real-time watchdog: nothing more is sent, so the motors stop 0.3 s after the last frame.
        await wait_for(lambda: emu.watchdog_trips != [], timeout=3.0)
        assert emu.watchdog_trips[0] == pytest.approx(emu.frames[-1][0] + 0.3)
        _, writer = await serial_asyncio.open_serial_connection(url=server.path, baudrate=9600)
        writer.write(b"012")  # unfinished when the server stops
        await writer.drain()
        await wait_for(lambda: emu.chip.pending == b"012")
        writer.close()
    assert emu.frame_count == 2 and emu.malformed_count == 1  # the unfinished frame, at close


async def test_serve_pty_calls_ready_and_stops_on_the_event(tmp_path: Path) -> None:
    emu = Emulator(start_time=time.monotonic())
    stop = asyncio.Event()
    paths: list[str] = []
    link = tmp_path / "link"

    def ready(path: str) -> None:
        paths.append(path)
        stop.set()

    await asyncio.wait_for(serve_pty(emu, link=link, ready=ready, stop=stop), 5.0)
    assert paths and paths[0].startswith("/dev/pts/")
    assert not link.exists()


async def test_refuses_to_replace_a_regular_file_with_the_link(tmp_path: Path) -> None:
    precious = tmp_path / "precious"
    precious.write_text("keep me")
    with pytest.raises(ConfigError, match="not a symlink"):
        async with PtyServer(Emulator(start_time=time.monotonic()), link=precious):
            pass
    assert precious.read_text() == "keep me"


async def test_refuses_an_emulator_on_a_virtual_clock() -> None:
    with pytest.raises(ConfigError, match="start_time=time.monotonic"):
        await PtyServer(Emulator(start_time=0.0)).start()


async def test_bad_render_name_is_refused_before_serving(tmp_path: Path) -> None:
    process = await asyncio.create_subprocess_exec(
        sys.executable,
        "-m",
        "firmware_emulator",
        "--pty",
        "--render",
        str(tmp_path / "out.jpg"),
        cwd=REPO,
        stdout=asyncio.subprocess.PIPE,
        stderr=asyncio.subprocess.PIPE,
    )
    out, err = await asyncio.wait_for(process.communicate(), 15.0)
    assert process.returncode == 1
    assert out == b"" and b"out.jpg" in err and b".png or .svg" in err
