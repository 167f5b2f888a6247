"""babi and the Wyoming protocol (Home Assistant's voice services).

Servers (`babi serve asr|tts`): `asr_server` offers babi's vosk recognizer, `tts_server`
its espeak-ng voice, each announcing itself correctly to ``describe``. Clients: `asr_client`,
`tts_client` and `wake_client` use any Wyoming service (faster-whisper, Piper,
openWakeWord, or another BaBi) behind the same seams as babi's local engines, with those
local engines as the fallback when the service is down or slow. See docs/integrations.md.
"""
