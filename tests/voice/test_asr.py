"""The vosk recognizer with the real small English model on espeak-ng speech."""

from __future__ import annotations

import asyncio
import threading
from pathlib import Path

import pytest

from babi.errors import ConfigError, ModelError
from babi.voice.asr import AsrConfig, AsrMode, Recognizer, decoding_dir, load_model

from .support import Clip, clip, contains_command, needs_espeak, word_overlap

pytestmark = needs_espeak

PHRASES = ("open", "close", "come on", "dance", "sing", "stop")
"""A fixed grammar: these tests are about the recognizer, not the command list."""


async def recognize(rec: Recognizer, pcm: bytes, chunk: int = 960) -> tuple[list[str], str]:
    partials = []
    for i in range(0, len(pcm), chunk):
        partials.append(await rec.accept(pcm[i : i + chunk]))
    hyp = await rec.finish()
    return partials, hyp.text


@pytest.mark.parametrize("voice, rate", [("en-us", 160), ("en-gb", 170), ("en+f3", 140)])
async def test_grammar_mode_hears_each_command(model_path: Path, voice: str, rate: int) -> None:
    async with Recognizer(AsrConfig(model_path=model_path, mode="grammar"), list(PHRASES)) as rec:
        for command in ("open", "close", "come on", "sing"):
            _, text = await recognize(rec, clip(command, voice, rate).pcm)
            assert text == command, f"{voice}: {command!r} heard as {text!r}"


async def test_free_mode_gives_chat_text(model_path: Path) -> None:
    async with Recognizer(AsrConfig(model_path=model_path, mode="free"), []) as rec:
        _, text = await recognize(rec, clip("are you happy", "en-gb", 170).pcm)
        assert text == "are you happy"
        _, text = await recognize(rec, clip("can I chat with you", "en-gb", 170).pcm)
        assert word_overlap("can I chat with you", text) >= 0.6, text


async def test_both_mode_keeps_chat_out_of_the_grammar(model_path: Path) -> None:
    async with Recognizer(AsrConfig(model_path=model_path, mode="both"), list(PHRASES)) as rec:
        _, text = await recognize(rec, clip("close").pcm)
        assert text == "close"
        await rec.accept(clip("can I chat with you", "en-gb", 170).pcm)
        hyp = await rec.finish()
        # The grammar alone forces chat onto commands; the free text wins.
        assert hyp.grammar_text is not None and "[unk]" in hyp.grammar_text
        assert hyp.mode is AsrMode.FREE and hyp.text == hyp.free_text
        assert word_overlap("can I chat with you", hyp.text) >= 0.6 and not contains_command(hyp.text, PHRASES)


async def test_partials_stream_before_the_end(model_path: Path) -> None:
    async with Recognizer(AsrConfig(model_path=model_path, mode="grammar"), list(PHRASES)) as rec:
        c = clip("come on")
        partials, text = await recognize(rec, c.pcm)
        end_chunk = int(c.speech_end * 16000 * 2 / 960)
        assert "come on" in partials[: end_chunk + 10], partials
        assert text == "come on"


async def test_reset_drops_the_utterance(model_path: Path) -> None:
    async with Recognizer(AsrConfig(model_path=model_path, mode="both"), list(PHRASES)) as rec:
        await rec.accept(clip("open").pcm)
        await rec.reset()
        _, text = await recognize(rec, clip("close").pcm)
        assert text == "close"


async def test_vosk_runs_off_the_event_loop_thread(model_path: Path) -> None:
    loop_thread = threading.get_ident()
    ticks = 0

    async def ticker() -> None:
        nonlocal ticks
        while True:
            ticks += 1
            await asyncio.sleep(0)

    async with Recognizer(AsrConfig(model_path=model_path, mode="both"), list(PHRASES)) as rec:
        assert rec._lead_executor is not None
        worker = await asyncio.get_running_loop().run_in_executor(rec._lead_executor, threading.get_ident)
        assert worker != loop_thread
        task = asyncio.create_task(ticker())
        await recognize(rec, clip("what is Newton's first law").pcm)
        task.cancel()
    assert ticks > 50, "the loop kept running while vosk decoded"


def test_model_is_loaded_once(model_path: Path) -> None:
    assert load_model(model_path) is load_model(model_path)


async def test_missing_model_says_how_to_get_it(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("BABI_MODELS_DIR", str(tmp_path))
    monkeypatch.delenv("BABI_VOSK_MODEL", raising=False)
    with pytest.raises(ModelError, match="babi model download en"):
        async with Recognizer(AsrConfig(), ["open"]):
            pass


def test_config_is_validated() -> None:
    with pytest.raises(ConfigError, match="asr.mode"):
        AsrConfig(mode="chatty")  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="asr.sample_rate"):
        AsrConfig(sample_rate=8000)
    with pytest.raises(ConfigError, match="command phrase"):
        Recognizer(AsrConfig(mode="grammar"), [])


@pytest.mark.parametrize("mode", ["both", "grammar"])
async def test_worn_recognizers_are_renewed_between_utterances_and_keep_working(model_path: Path, mode: str) -> None:
    config = AsrConfig(model_path=model_path, mode=mode, renew_after_s=1.0)
    async with Recognizer(config, list(PHRASES)) as rec:
        texts = []
        for command in ("open", "close", "sing"):
            _, text = await recognize(rec, clip(command).pcm)  # each clip is over 1.5 s
            texts.append(text)
        await rec.accept(clip("open").pcm[:9600])
        await rec.reset()
        _, text = await recognize(rec, clip("come on").pcm)
        texts.append(text)
        await rec.reset()  # queued behind the last renewal on each worker
        # Renewed after each of the four utterances, not after the 0.3 s one dropped.
        assert rec.renewals == 4 * (2 if mode == "both" else 1)
    assert rec.renewals == 4 * (2 if mode == "both" else 1), "the count is kept once closed"
    assert texts == ["open", "close", "sing", "come on"]


async def test_recognizers_are_kept_when_renewal_is_off(model_path: Path) -> None:
    async with Recognizer(AsrConfig(model_path=model_path), list(PHRASES)) as rec:
        for command in ("open", "close"):
            await recognize(rec, clip(command).pcm)
    assert rec.renewals == 0


def test_renewal_and_command_silence_settings_are_checked() -> None:
    with pytest.raises(ConfigError, match="voice.asr.renew_after_s: must be >= 0"):
        AsrConfig(renew_after_s=-1)
    with pytest.raises(ConfigError, match="voice.asr.command_end_silence_ms: must be 0..10000"):
        AsrConfig(command_end_silence_ms=-5)
    with pytest.raises(ConfigError, match="voice.asr.batch_ms: must be 0..2000"):
        AsrConfig(batch_ms=5000)


async def test_the_cleaned_grammar_hears_the_cleaned_audio_beside_the_raw(model_path: Path) -> None:
    """`cleaned_grammar`: a second grammar recognizer fed what the free one hears; its
    readings are its own (other audio, other scores), renewed with the others."""
    from babi.config import CleanupConfig
    from babi.voice.cleanup import AudioCleaner

    pcm = clip("open", "en-gb", 170, 10.0, seed=3).pcm
    cleaner = AudioCleaner(CleanupConfig(noise_suppression=4))
    config = AsrConfig(model_path=model_path, mode="grammar", renew_after_s=0.5)
    async with Recognizer(config, list(PHRASES), alternatives=5, cleaned_grammar=True) as rec:
        assert rec.cleaned_grammar
        for i in range(0, len(pcm) - 959, 960):
            await rec.accept(pcm[i : i + 960], cleaner.process(pcm[i : i + 960]))
        raw, cleaned = await rec.finish_grammars()
        assert raw and cleaned
        assert raw[0].text == cleaned[0].text == "open"
        assert raw[0].score != cleaned[0].score
        await rec.finish_free()
        await rec.accept(pcm[:960])
        assert rec.renewals == 2
    async with Recognizer(config, list(PHRASES), alternatives=5) as rec:
        assert not rec.cleaned_grammar
        for i in range(0, len(pcm) - 959, 960):
            await rec.accept(pcm[i : i + 960], cleaner.process(pcm[i : i + 960]))
        alone, none = await rec.finish_grammars()
        assert none == [] and alone[0].text == "open"


def test_max_active_is_written_into_a_view_of_its_own(model_path: Path) -> None:
    default, capped = decoding_dir(model_path), decoding_dir(model_path, 1000)
    assert default != capped
    assert (capped / "conf" / "model.conf").read_text().splitlines()[-1] == "--max-active=1000"
    assert "--max-active=1000" not in (default / "conf" / "model.conf").read_text()
    assert load_model(model_path, 1000) is load_model(model_path, 1000) is not load_model(model_path)
    with pytest.raises(ConfigError, match="voice.asr.max_active: must be >= 200"):
        AsrConfig(max_active=50)


async def test_the_free_decoder_searches_as_wide_as_max_active_lets_it(model_path: Path) -> None:
    """The setting reaches Kaldi: a search cut to the model's min-active hears three long
    sentences otherwise than the model's own 3000 states do."""
    sentences = [
        "the weather was nice all week and we went to the market",
        "my brother said he would call me after dinner tonight",
        "there is a lot of traffic on the bridge this morning",
    ]
    pcm = b"".join(clip(s, "en-gb", 170).pcm for s in sentences)
    texts = []
    for max_active in (None, 200):
        async with Recognizer(AsrConfig(model_path=model_path, mode="free", max_active=max_active), []) as rec:
            texts.append((await recognize(rec, pcm))[1])
    assert word_overlap(" ".join(sentences), texts[0]) >= 0.6, texts
    assert texts[0] != texts[1], texts


@pytest.mark.parametrize("mode", ["both", "grammar"])
async def test_a_dropped_utterance_leaves_nothing_behind(model_path: Path, mode: str) -> None:
    """What the VAD drops (`reset`) must not adapt the features the next utterance is
    decoded with: vosk's own Reset kept the i-vector it had estimated on the dropped
    noise. Never renewed here, so only the reset can make the two equal."""
    import numpy as np

    noise = (np.random.default_rng(0).normal(0, 3000, 16000)).astype("<i2").tobytes()
    pcm = clip("could you fold up", "en-us", 175, 10.0, seed=2).pcm
    config = AsrConfig(model_path=model_path, mode=mode, renew_after_s=0)

    async def readings(rec: Recognizer) -> tuple[list[tuple[str, float]], str | None]:
        await rec.begin()
        for i in range(0, len(pcm) - 959, 960):
            await rec.accept(pcm[i : i + 960])
        grammar = await rec.finish_grammar()
        return [(a.text, a.score) for a in grammar], await rec.finish_free()

    async with Recognizer(config, list(PHRASES), alternatives=5) as rec:
        alone = await readings(rec)
    async with Recognizer(config, list(PHRASES), alternatives=5) as rec:
        await rec.begin()
        for i in range(0, len(noise), 960):
            await rec.accept(noise[i : i + 960])
        await rec.reset()
        after_noise = await readings(rec)
        again = await readings(rec)
        assert rec.renewals == 0
    assert after_noise == alone == again


def _shorter_than_a_batch(c: Clip) -> bytes:
    """The clip cut 0.4 s after its speech, under the tests' 2 s batch."""
    pcm = c.pcm[: 2 * int((c.speech_end + 0.4) * 16000)]
    assert len(pcm) < 2 * 16000 * 2
    return pcm


async def test_the_free_recognizer_hears_its_last_batch_at_the_end(model_path: Path) -> None:
    """The free recognizer is sent audio in batches (`batch_ms`); with a batch longer
    than the clip everything it hears is sent when the utterance closes."""
    config = AsrConfig(model_path=model_path, mode="both", batch_ms=2000)
    pcm = _shorter_than_a_batch(clip("are you happy", "en-gb", 170))
    async with Recognizer(config, list(PHRASES)) as rec:
        _, text = await recognize(rec, pcm)
    assert text == "are you happy"


async def test_the_cleaned_grammar_hears_its_last_batch_at_the_end(model_path: Path) -> None:
    pcm = _shorter_than_a_batch(clip("come on", "en-us", 160))
    config = AsrConfig(model_path=model_path, mode="grammar", batch_ms=2000)
    async with Recognizer(config, list(PHRASES), alternatives=5, cleaned_grammar=True) as rec:
        for i in range(0, len(pcm), 960):
            await rec.accept(pcm[i : i + 960])
        raw, cleaned = await rec.finish_grammars()
    assert raw[0].text == cleaned[0].text == "come on"


async def test_a_dropped_utterance_leaves_no_batched_audio_behind(model_path: Path) -> None:
    config = AsrConfig(model_path=model_path, mode="both", batch_ms=2000, renew_after_s=0)
    chat = _shorter_than_a_batch(clip("are you happy", "en-gb", 170))

    async def free_text(rec: Recognizer) -> str | None:
        for i in range(0, len(chat), 960):
            await rec.accept(chat[i : i + 960])
        return (await rec.finish()).free_text

    async with Recognizer(config, list(PHRASES)) as rec:
        await rec.accept(_shorter_than_a_batch(clip("dance", "en-us", 160)))
        await rec.reset()
        after_reset = await free_text(rec)
    async with Recognizer(config, list(PHRASES)) as rec:
        alone = await free_text(rec)
    assert after_reset == alone == "are you happy"
