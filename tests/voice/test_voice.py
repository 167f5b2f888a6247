"""The voice front end end to end: espeak-ng speech -> webrtcvad -> vosk (real model) -> Heard."""

from __future__ import annotations

import asyncio
from pathlib import Path

import numpy as np
import pytest

from babi.config import Config, parse_config
from babi.errors import ConfigError
from babi.voice.asr import AsrConfig, AsrMode, Recognizer
from babi.voice.capture import PcmBufferSource
from babi.voice.capture.source import float_to_pcm16
from babi.voice.cleanup import CleanupConfig
from babi.voice.frontend import Heard, VoiceFrontEnd
from babi.voice.vad import VadConfig
from tests.support.clips import active_bounds, espeak, silence
from tests.support.speech import babble, mix, to_pcm16

from .support import Collector, clip, needs_espeak, word_overlap

pytestmark = needs_espeak

VOICES = [("en-us", 160), ("en-gb", 170), ("en+f3", 140)]


async def hear(
    pcm: bytes,
    model_path: Path,
    *,
    vad: VadConfig | None = None,
    mode: str = "both",
    command_end_silence_ms: int = AsrConfig().command_end_silence_ms,
    continued_end_silence_ms: int = AsrConfig().continued_end_silence_ms,
    command_stable_ms: int = AsrConfig().command_stable_ms,
    is_speaking=lambda: False,
    frame_ms: int = 30,
    recognizer: Recognizer | None = None,
    cleanup: CleanupConfig | None = None,
) -> tuple[list[Heard], VoiceFrontEnd]:
    got = Collector()
    front = VoiceFrontEnd(
        PcmBufferSource(pcm, frame_ms=frame_ms),
        vad,
        AsrConfig(
            model_path=model_path,
            mode=mode,
            command_end_silence_ms=command_end_silence_ms,
            continued_end_silence_ms=continued_end_silence_ms,
            command_stable_ms=command_stable_ms,
        ),
        on_heard=got,
        is_speaking=is_speaking,
        recognizer=recognizer,
        cleanup=cleanup,
    )
    await front.run()
    return got.heard, front


async def test_commands_are_recognized_across_voices_and_noise(model_path: Path) -> None:
    commands = ("open", "close", "come on", "do a dance", "sing a song")
    hits = dict.fromkeys(commands, 0)
    misses = []
    names = {"open": "open", "close": "close", "come on": "come_on", "do a dance": "dance", "sing a song": "sing"}
    probe = VoiceFrontEnd(PcmBufferSource(b""), on_heard=Collector())
    async with Recognizer(
        AsrConfig(model_path=model_path), probe.grammar, alternatives=10, cleaned_grammar=probe.cleaned_grammar
    ) as rec:
        for seed, (snr_db, (voice, rate), command) in enumerate(
            (s, v, c) for s in (None, 20.0) for v in VOICES for c in commands
        ):
            heard, _ = await hear(clip(command, voice, rate, snr_db, seed=seed).pcm, model_path, recognizer=rec)
            if any(
                h.intent is not None and h.intent.is_command and h.intent.command.name == names[command] for h in heard
            ):
                hits[command] += 1
            else:
                misses.append((voice, snr_db, command, [h.text for h in heard]))
    # Of 6 conditions (3 espeak voices x clean/20 dB) each command must be heard in 4,
    # and 80 % overall; espeak's robotic "dance" is the small model's hardest word.
    # benchmarks/voice.py reports the full table.
    assert all(n >= 4 for n in hits.values()), (hits, misses)
    assert sum(hits.values()) >= 24, (hits, misses)


async def test_chat_sentences_come_out_as_free_text(model_path: Path) -> None:
    overlaps: list[float] = []
    for text, voice, rate in [
        ("are you happy", "en-us", 160),
        ("what is Newton's first law", "en+f3", 140),
        ("can I chat with you", "en-gb", 170),
    ]:
        heard, _ = await hear(clip(text, voice, rate).pcm, model_path)
        assert len(heard) == 1, [h.text for h in heard]
        (h,) = heard
        assert h.mode is AsrMode.FREE and not h.early_commit
        overlaps.append(word_overlap(text, h.text))
        assert overlaps[-1] >= 0.4, h.text
        assert h.intent is not None and h.intent.kind == "chat"
    # Noise suppression (on by default) moves single sentences either way: en-gb "can I
    # chat with you" comes out as "much off with you", while the benchmark's 63 chat
    # sentences gain word overlap on average (docs/voice.md).
    assert sum(overlaps) / len(overlaps) >= 0.6, overlaps


async def test_silence_and_noise_give_no_utterance_and_no_recognition(model_path: Path) -> None:
    heard, front = await hear(silence(20.0), model_path)
    assert heard == [] and front.stats.recognized_frames == 0
    for dbfs in (-50.0, -40.0, -35.0):
        heard, front = await hear(silence(15.0, noise_dbfs=dbfs, seed=int(-dbfs)), model_path)
        assert heard == [], (dbfs, [h.text for h in heard])
        # Recognition only runs on speech: at most a stray onset's worth of frames reach vosk.
        assert front.stats.recognized_frames <= 30, (dbfs, front.stats)


async def test_pre_roll_keeps_the_first_phoneme(model_path: Path) -> None:
    # The pre-roll alone: with noise suppression on, this clip's "stop" is heard
    # without pre-roll too.
    c, off = clip("stop", "en-gb", 170), CleanupConfig(noise_suppression=0)
    with_pre_roll, _ = await hear(c.pcm, model_path, vad=VadConfig(pre_roll_ms=300), mode="free", cleanup=off)
    without, _ = await hear(c.pcm, model_path, vad=VadConfig(pre_roll_ms=0), mode="free", cleanup=off)
    assert [h.text for h in with_pre_roll] == ["stop"]
    # Without it the /s/ before the VAD's onset is lost ("op").
    assert "stop" not in [h.text for h in without]


async def test_a_long_monologue_is_cut_at_the_maximum_length(model_path: Path) -> None:
    text = (
        "once upon a time there was a little robot who lived in a phone and every morning it "
        "opened its box and looked at the sun and talked to everybody it met on the road"
    )
    c = clip(text, "en-us", 170)
    assert c.speech_end - c.speech_start > 7.0
    heard, _ = await hear(c.pcm, model_path, vad=VadConfig(max_utterance_ms=3000))
    reasons = [h.end_reason for h in heard]
    assert reasons.count("max_length") >= 2, reasons
    for h in heard:
        assert h.pos_final - h.pos_speech_start <= 3.0 + 0.35
    assert word_overlap(text, " ".join(h.text for h in heard)) >= 0.5


async def test_a_command_sentence_ends_after_the_command_silence(model_path: Path) -> None:
    vad = VadConfig(end_silence_ms=800)
    longest = AsrConfig().continued_end_silence_ms / 1000
    for command, name, voice, rate in [
        ("open", "open", "en-us", 160),
        ("come on", "come_on", "en+f3", 140),
        ("close", "close", "en-gb", 170),
        ("please open", "open", "en-us", 160),
    ]:
        c = clip(command, voice, rate)
        heard, _ = await hear(c.pcm, model_path, vad=vad)
        assert [h.text for h in heard] == [command]
        h = heard[0]
        assert h.early_commit and h.mode is AsrMode.GRAMMAR and h.end_reason == "command_silence"
        assert h.intent is not None and h.intent.command is not None and h.intent.command.name == name
        after_speech = h.pos_final - c.speech_end
        assert 0 <= after_speech < longest + 0.15, f"{command}: decided {after_speech * 1000:.0f} ms after speech"
        # With the rule off, the same clip waits for the end-of-utterance silence.
        late, _ = await hear(c.pcm, model_path, vad=vad, command_end_silence_ms=0)
        assert [x.early_commit for x in late] == [False]
        assert late[0].pos_final - late[0].pos_speech_end >= 0.8 - 1e-6


def _paused(head: str, tail: str, voice: str, rate: int, pause_s: float = 0.2) -> tuple[bytes, float]:
    """`head`, a pause, `tail`: the clip and where its speech ends (s)."""
    first, second = espeak(head, voice, rate), espeak(tail, voice, rate)
    first, second = first[slice(*active_bounds(first))], second[slice(*active_bounds(second))]
    lead, pause = np.zeros(8000, np.float32), np.zeros(int(16000 * pause_s), np.float32)
    speech = np.concatenate([lead, first, pause, second, np.zeros(16000, np.float32)])
    return float_to_pcm16(speech), (len(lead) + len(first) + len(pause) + len(second)) / 16000


@pytest.mark.parametrize(
    ("head", "tail", "name", "voice", "rate"),
    [("open up", "now", "open", "en-us", 160), ("fold up", "again", "close", "en-us+f4", 165)],
)
async def test_a_speaker_who_pauses_inside_a_command_is_not_cut_at_the_pause(
    model_path: Path, head: str, tail: str, name: str, voice: str, rate: int
) -> None:
    """ "open up ... now": the 200 ms pause ends the utterance under a 150 ms command
    silence (the default), not under a longer one for a sentence that does not end in a
    tail (``continued_end_silence_ms = 300``). Nor does the partial that stays "fold up"
    while "again" is spoken after the pause (``command_stable_ms``): speech after a pause
    means the speaker goes on."""
    pcm, end = _paused(head, tail, voice, rate)
    heard, _ = await hear(pcm, model_path, continued_end_silence_ms=300)
    assert [h.intent.command.name for h in heard if h.intent is not None and h.intent.is_command] == [name]
    assert heard[0].pos_final >= end - 0.05, f"decided {(end - heard[0].pos_final) * 1000:.0f} ms before the end"
    assert heard[0].grammar_text == f"{head} {tail}"
    cut, _ = await hear(pcm, model_path, continued_end_silence_ms=150)
    assert cut[0].pos_final < end - 0.05 and cut[0].end_reason == "command_silence"


def _in_babble(pcm: bytes, snr_db: float = 10.0) -> bytes:
    """`pcm` under the babble of three other talkers, at `snr_db`."""
    talkers = [
        espeak(text, voice, 170)
        for text, voice in [
            ("the weather was nice all week and we went to the market", "en-gb"),
            ("my brother said he would call me after dinner tonight", "en-us+f3"),
            ("there is a lot of traffic on the bridge this morning", "en-us+m3"),
        ]
    ]
    speech = np.frombuffer(pcm, dtype="<i2").astype(np.float32) / 32768.0
    return to_pcm16(mix(speech, babble(talkers, len(speech), np.random.default_rng(1)), snr_db))


async def test_a_command_in_babble_ends_when_its_partial_stops_changing(model_path: Path) -> None:
    """Babble is speech to the VAD, so no silence rule ends the command: the grammar
    partial staying one command sentence for ``command_stable_ms`` does, once the audio is
    the background's, well below the speaker's level (10 dB babble of three talkers, 3 s of
    it after the command)."""
    for command, name in [("turn around", "rotate"), ("sing a song", "sing")]:
        speech = espeak(command, "en-us", 160)
        speech = speech[slice(*active_bounds(speech))]
        padded = np.concatenate([np.zeros(8000, np.float32), speech, np.zeros(48000, np.float32)])
        end = (8000 + len(speech)) / 16000
        pcm = _in_babble(float_to_pcm16(padded))
        heard, _ = await hear(pcm, model_path)
        first = heard[0]
        assert first.intent is not None and first.intent.command is not None and first.intent.command.name == name
        assert first.end_reason == "command_stable" and first.early_commit
        assert 0 <= first.pos_final - end < 1.0, f"{command}: decided {(first.pos_final - end) * 1000:.0f} ms after"
        # Without the rule the VAD hears the babble to the end of the clip.
        late, _ = await hear(pcm, model_path, command_stable_ms=0)
        assert late[0].end_reason == "flush" and late[0].pos_final - end > 2.5


async def test_a_speaker_who_pauses_in_babble_is_not_cut_by_the_stable_partial(model_path: Path) -> None:
    """In babble the VAD hears no pause, and the partial stays "turn around" while
    "again" is spoken after one: the rule waits until the audio is only the background."""
    pcm, end = _paused("turn around", "again", "en-gb+m7", 150, pause_s=0.25)
    heard, _ = await hear(_in_babble(pcm), model_path)
    first = heard[0]
    assert first.intent is not None and first.intent.command is not None and first.intent.command.name == "rotate"
    assert first.pos_final >= end - 0.05, f"decided {(end - first.pos_final) * 1000:.0f} ms before the end"
    assert first.grammar_text == "turn around again"


async def test_a_negated_command_is_heard_as_its_own_chat_sentence(model_path: Path) -> None:
    """The grammar holds "don't open up" as a chat sentence: the negated reading wins and
    moves nothing (two voices, clean and at 20 dB)."""
    for text, voice, rate, snr_db in [
        ("don't open up", "en-us", 160, None),
        ("please don't turn around", "en-gb", 170, None),
        ("do not close", "en-us", 160, 20.0),
    ]:
        heard, front = await hear(clip(text, voice, rate, snr_db).pcm, model_path)
        assert text in front.grammar
        assert [h.intent.is_command for h in heard if h.intent is not None] == [False], (text, heard)
        assert heard[0].grammar_text == text, (text, heard[0].grammar_text)


async def test_the_name_read_bab_eye_still_calls_the_robot(model_path: Path) -> None:
    """espeak-ng reads "babi" as /b'abaI/ ("bab-eye"), which the small model hears as
    "mom i" or "my" unless the grammar has a name that sounds so ("bob i"), after a call
    too ("hi babi stop" was "hi mom i stop" with the name alone)."""
    for text, heard_as, command, voice, rate, snr_db in [
        ("babi open", "bob i open", "open", "en-gb", 160, None),
        ("babi dance", "bob i dance", "dance", "en-gb-x-rp+m2", 170, None),
        ("babi stop", "bob i stop", "stop", "en-gb+f3", 160, 20.0),
        ("hi babi stop", "hi bob i stop", "stop", "en-gb+f3", 160, None),
    ]:
        heard, front = await hear(clip(text, voice, rate, snr_db).pcm, model_path)
        assert heard_as in front.grammar
        commands = [h.intent.command.name for h in heard if h.intent is not None and h.intent.is_command]
        assert commands == [command], (text, voice, [h.text for h in heard])


async def test_chat_does_not_end_early_on_the_shorter_silence(model_path: Path) -> None:
    c = clip("tell me a joke", "en-gb", 170)
    heard, _ = await hear(c.pcm, model_path, command_end_silence_ms=200)
    assert [h.end_reason for h in heard] == ["silence"]
    assert heard[0].pos_final - heard[0].pos_speech_end >= VadConfig().end_silence_ms / 1000 - 1e-6


async def test_half_duplex_only_the_stop_word_gets_through(model_path: Path) -> None:
    pcm = clip("open").pcm + clip("can I chat with you").pcm + clip("stop").pcm
    heard, front = await hear(pcm, model_path, is_speaking=lambda: True)
    assert [(h.text, h.barge_in) for h in heard] == [("stop", True)]
    assert front.stats.dropped.get("while_speaking", 0) >= 2


async def test_speaking_state_is_read_per_frame(model_path: Path) -> None:
    speaking = False
    loop_frames = 0

    def is_speaking() -> bool:
        nonlocal loop_frames
        loop_frames += 1
        return speaking

    open_clip = clip("open")
    heard, _ = await hear(open_clip.pcm + clip("close").pcm, model_path, is_speaking=is_speaking)
    assert [h.text for h in heard] == ["open", "close"] and loop_frames > 0


async def test_source_frames_of_another_size_are_recut(model_path: Path) -> None:
    heard, _ = await hear(clip("close").pcm, model_path, frame_ms=10)
    assert [h.text for h in heard] == ["close"]


async def test_a_failing_handler_does_not_stop_listening(model_path: Path) -> None:
    seen: list[str] = []

    async def flaky(h: Heard) -> None:
        seen.append(h.text)
        if len(seen) == 1:
            raise RuntimeError("boom")

    front = VoiceFrontEnd(
        PcmBufferSource(clip("open").pcm + clip("close").pcm),
        asr_config=AsrConfig(model_path=model_path),
        on_heard=flaky,
    )
    await front.run()
    assert seen == ["open", "close"]


async def test_cancelling_run_stops_cleanly(model_path: Path) -> None:
    got = Collector()
    front = VoiceFrontEnd(
        PcmBufferSource(clip("open").pcm * 50, realtime=True),
        asr_config=AsrConfig(model_path=model_path),
        on_heard=got,
    )
    task = asyncio.create_task(front.run())
    while not got.heard:
        await asyncio.sleep(0.05)
    task.cancel()
    with pytest.raises(asyncio.CancelledError):
        await task
    assert got.texts[0] == "open"
    assert front.recognizer is None


async def test_paced_latency_is_measured_from_the_end_of_speech(model_path: Path) -> None:
    """Loop-time fields: in real time, end of speech -> commit is the audio wait plus decode time."""
    c = clip("sing", "en-us", 160)
    got = Collector()
    front = VoiceFrontEnd(
        PcmBufferSource(c.pcm, realtime=True), asr_config=AsrConfig(model_path=model_path), on_heard=got
    )
    await front.run()
    (h,) = got.heard
    assert h.early_commit
    assert h.t_speech_start < h.t_speech_end < h.t_final
    audio_wait = h.pos_final - h.pos_speech_end
    assert audio_wait <= h.latency < audio_wait + 0.5


def test_voice_settings_from_a_config_table() -> None:
    voice = parse_config(
        '[voice]\nstop_words = ["stop", "halt"]\n[voice.vad]\nend_silence_ms = 400\n'
        '[voice.asr]\nmode = "grammar"\nmodel_path = "/m"\n'
    ).voice
    assert voice.vad.end_silence_ms == 400 and voice.asr.mode is AsrMode.GRAMMAR and str(voice.asr.model_path) == "/m"
    assert voice.stop_words == ("stop", "halt")
    assert parse_config("").voice == Config().voice


@pytest.mark.parametrize(
    "table, message",
    [
        ("[voice.vadd]", "voice.vadd: unknown key"),
        ("[voice.vad]\nend_silence = 3", "voice.vad.end_silence: unknown key"),
        ('[voice.vad]\nend_silence_ms = "x"', "voice.vad.end_silence_ms: must be a whole number"),
        ("[voice.vad]\nframe_ms = 25", "voice.vad.frame_ms: must be one of"),
        ('[voice.asr]\nmode = "loud"', "voice.asr.mode: must be one of"),
        ("[voice]\nasr = []", "voice.asr: must be a table"),
        ('[voice]\nstop_words = "stop"', "voice.stop_words: must be a list"),
    ],
)
def test_voice_settings_errors_name_the_key(table: str, message: str) -> None:
    with pytest.raises(ConfigError, match=message) as info:
        parse_config(table + "\n", source="babi.toml")
    assert str(info.value).startswith("babi.toml")
