"""Simulated speakers: keyword clips, background noise and command sentences.

Speech comes from a real formant synthesiser, eSpeak NG (the ``espeakng-loader`` package
ships ``libespeak-ng`` and its voice data; it is called through ``ctypes`` and works
offline). A *speaker* is an eSpeak English voice (an accent such as ``en-us`` or
``en-gb-x-rp`` with a voice variant such as ``+f3``) with its own base pitch, pitch range,
speaking rate and loudness, drawn once; every repetition jitters pitch, rate and loudness
around them. eSpeak speaks at 22,050 Hz; its output is resampled to 16 kHz with a
polyphase anti-aliasing filter (``scipy.signal.resample_poly``, 320/441).

Determinism: eSpeak NG keeps state between utterances in static variables that
``espeak_Terminate`` does not reset (the glottal-source phase and pitch flutter carry
over), so the same text with the same parameters gives different samples depending on
what was spoken before. Each utterance is therefore spoken by a freshly loaded copy of
the library (``dlopen`` / ``dlclose``, about 2 ms), with ``espeak_ng_SetRandSeed`` set
from the generator's ``rng``: an utterance is a pure function of (text, voice, pitch,
range, rate, seed), and the same ``rng`` seed gives the same bytes. Every voice of every
shipped config was checked to be deterministic this way (``tests/world``).

Speakers and splits: keyword speakers are ``f00 …`` (female voices) and ``m00 …`` (male
voices), ``speakers_per_gender`` of each; the keyword spotter splits them 80/10/10 into
train/dev/test by the hash of the id. Command sentences are spoken only by held-out
speakers, which never say a keyword clip: the test sentences by ``sf00, sf01, sm00, sm01``
(``sentence_*_voices``), the calibration sentences by ``cf00, cf01, cm00, cm01``
(``calibration_*_voices``), so the multimodal test set measures generalisation to speakers
that neither the classifiers nor the fusion calibration have heard. A voice is identified
by its eSpeak *variant* (the part after ``+``: the same variant in another accent is the
same vocal tract): every speaker of the world has a variant of its own
(:func:`speaker_voices`), and babble noise is spoken by variants that are no speaker's.
"""

from __future__ import annotations

import re

import numpy as np
from ml_collections import config_dict
from scipy import signal

from jaxintent.data.types import SAMPLE_RATE, KeywordClips, Sentences
from jaxintent.scenario import Scenario
from jaxintent.world._espeak import _ESPEAK_RATE, speak
from jaxintent.world._voices import (  # noqa: F401 -- public names re-exported here
    HELD_OUT_SPLITS,
    SPEAKER_VOICE_FIELDS,
    _check_split,
    _check_voices,
    _speakers,
    _Voice,
    speaker_voices,
    voice_variant,
)

CLIP_SAMPLES = SAMPLE_RATE  # one second
NOISE_KINDS = ("white", "pink", "hum", "babble")
_FULL_SCALE = 32_768.0


def default_config() -> config_dict.ConfigDict:
    """World parameters for the simulated speakers, each with the reason for its value."""
    c = config_dict.ConfigDict()
    # Voices: eSpeak variants whose median F0 on "tomato" (YIN, default pitch) measured
    # 160-230 Hz (female) and 85-105 Hz (male), spread over five English accents so that
    # speakers differ in pronunciation as well as in voice.
    c.female_voices = ["en-us+f1", "en-us+f2", "en-gb-x-rp+f3", "en+f4", "en-us+f5",
                       "en-gb-scotland+Andrea", "en-029+Annie", "en-us+belinda"]
    c.male_voices = ["en-us+m1", "en+m2", "en-gb-x-rp+m3", "en-us+m4", "en-gb-scotland+m5",
                     "en-us+m6", "en-029+m7", "en-us-nyc+Lee"]
    # The world issue asks for at least 16 speakers, 8 of each gender. Keyword speaker i
    # speaks with voice i: every speaker has a variant of its own, so a speaker-disjoint
    # split of the clips is also voice-disjoint (more speakers need longer lists).
    c.speakers_per_gender = 8
    # Held-out voices for the command sentences (never in a keyword clip): the test
    # sentences' and, apart from them, the calibration sentences' (fusion weights and gate
    # thresholds are fitted on speakers the test set does not contain either).
    c.sentence_female_voices = ["en-us+linda", "en-gb-x-rp+steph"]
    c.sentence_male_voices = ["en-us+Andy", "en+travis"]
    c.calibration_female_voices = ["en-gb-scotland+grandma", "en-us+shelby"]
    c.calibration_male_voices = ["en-gb-x-rp+john", "en-us+Hugo"]
    c.repetitions = 10  # per speaker and word, as the world issue asks
    # Per-speaker draws (uniform in the range). eSpeak's pitch and range are 0-100 with
    # 50 the voice's own; ±15 moves F0 by about ±20 %, within one gender's spread.
    c.pitch = (35, 65)
    c.pitch_range = (30, 70)      # intonation: monotone .. lively
    c.rate_wpm = (150, 190)       # eSpeak's default is 175 words/min; keeps words < 1 s
    c.level_dbfs = (-28.0, -18.0)  # speech RMS: a close microphone, quiet to loud talker
    # Per-repetition jitter (uniform ± around the speaker's own value).
    c.pitch_jitter = 5
    c.rate_jitter_wpm = 10
    c.level_jitter_db = 2.0
    # Every recording carries its room's noise floor (white/pink/hum) at this SNR:
    # keyword clips were "recorded" close to the speaker in a quiet room; the command
    # sentences in the kitchen, with the robot running and a table microphone.
    c.keyword_snr_db = (20.0, 40.0)
    c.sentence_snr_db = (5.0, 25.0)
    c.sentence_pad_s = (0.1, 0.5)  # silence before and after a sentence, as a recorder keeps
    # Background-noise recordings ("silence" class and training augmentation). Their level
    # matches the Speech Commands background files that Honk's mixing gain (≤ 0.1) was
    # chosen for, so Honk's recipe gives the same SNRs here.
    c.noise_kinds = list(NOISE_KINDS)
    c.noise_per_kind = 2
    c.noise_seconds = 30.0
    c.noise_level_dbfs = -15.0
    c.hum_hz = 50.0  # European mains (the original study was run in Germany)
    c.babble_talkers = 6  # enough overlapping talkers to be unintelligible
    # Babble talkers are nobody's speaker: no variant of a speaker above (steph2 differs
    # from the test voice steph only in formant amplitudes, but is a variant of its own).
    c.babble_voices = ["en+aunty", "en+anika", "en+Marco", "en+michel", "en-us+steph2",
                       "en+antonio", "en-gb-x-gbclan+m8", "en-gb-x-gbcwmd+Alicia"]
    # Other speech for babble: no keyword may occur in it (checked against the scenario).
    c.babble_texts = [
        "the meeting starts at nine tomorrow morning",
        "she read the newspaper on the train",
        "we should paint the fence before winter",
        "my brother moved to a small village last year",
        "the children played football in the garden",
        "nobody knew where the old key was hidden",
        "it has been raining since early this afternoon",
        "turn left after the bridge and follow the river",
    ]
    return c


def synthesize_keywords(scenario: Scenario, config: config_dict.ConfigDict,
                        rng: np.random.Generator) -> KeywordClips:
    """Isolated keywords and unknown words from every keyword speaker, plus noise.

    Assumptions: each word is spoken alone (no carrier phrase), trimmed of eSpeak's
    leading/trailing silence and centred in exactly one second (a word longer than a
    second, which the default rates never produce, is cut to its central second); its
    RMS is the speaker's level ± jitter; each clip carries a noise floor (white, pink or
    hum) at ``keyword_snr_db``. Noise recordings are independent of the clips.

    Args:
      scenario: supplies the keywords and ``unknown_words``.
      config: ``default_config()``-shaped world speech section.
      rng: the only source of randomness.

    Returns:
      ``KeywordClips`` with ``speakers_per_gender * 2 * repetitions * n_words`` clips,
      ordered by speaker, word, repetition; ``noise`` is
      ``[len(noise_kinds) * noise_per_kind, noise_seconds * 16000]``.
    """
    _check_config(config, scenario)
    words = scenario.keywords + tuple(scenario.unknown_words)
    voices = _speakers(config, rng, "keywords")
    audio, spoken, speakers = [], [], []
    for v in voices:
        for word in words:
            for _ in range(config.repetitions):
                speech = _speak_jittered(word, v, config, rng)
                audio.append(_fit_to_clip(speech))
                spoken.append(word)
                speakers.append(v.speaker)
    audio = np.stack(audio)
    floor_snr = rng.uniform(*config.keyword_snr_db, size=len(audio))
    for clip, snr in zip(audio, floor_snr, strict=True):
        kind = ("white", "pink", "hum")[rng.integers(3)]
        clip += _scaled_noise(kind, CLIP_SAMPLES, _rms_db(clip[np.abs(clip) > 0]) - snr,
                              config, rng)
    noise, kinds = _noise_recordings(config, rng)
    return KeywordClips(audio=_to_pcm(audio), words=np.asarray(spoken),
                        speakers=np.asarray(speakers), noise=noise, noise_kinds=kinds)


def synthesize_noise(scenario: Scenario, config: config_dict.ConfigDict,
                     rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Background-noise recordings alone, as ``synthesize_keywords`` makes its ``noise``.

    ``noise_per_kind`` recordings of each of ``noise_kinds``, ``noise_seconds`` long at
    ``noise_level_dbfs``. Called with a stream of its own (see
    :func:`jaxintent.world.evaluation_noise`) it gives recordings apart from the training
    ones, of the same kinds and level, for degrading evaluation episodes.

    Args:
      scenario: checks that no babble text holds a keyword.
      config: world speech section.
      rng: the only source of randomness.

    Returns:
      ``(noise, kinds)``: [B, L] int16 recordings and their [B] kind names.
    """
    _check_config(config, scenario)
    return _noise_recordings(config, rng)


def synthesize_sentences(scenario: Scenario, config: config_dict.ConfigDict,
                         labels: np.ndarray, rng: np.random.Generator, *,
                         split: str = "test") -> Sentences:
    """One command sentence per label, spoken by one split's held-out speakers.

    Assumptions: the template is drawn uniformly from ``scenario.templates_for(label)``
    and the speaker uniformly from the split's held-out speakers (test: ``sf00 …``,
    ``sm00 …`` from ``sentence_*_voices``; calibration: ``cf00 …``, ``cm00 …`` from
    ``calibration_*_voices``; none of them says a keyword clip); a sentence is one eSpeak
    utterance (so the keyword is coarticulated with its neighbours, unlike the isolated
    training words), with ``sentence_pad_s`` of silence either side and a kitchen noise
    floor of any kind (babble included) at ``sentence_snr_db``.

    Args:
      scenario: supplies keywords and templates.
      config: world speech section.
      labels: [E] intention indices.
      rng: the only source of randomness.
      split: whose voices speak: ``"test"`` or ``"calibration"`` (``HELD_OUT_SPLITS``).

    Returns:
      ``Sentences`` with one int16 16 kHz waveform per label (lengths differ).
    """
    _check_config(config, scenario)
    _check_split(split)
    labels = np.asarray(labels)
    if labels.ndim != 1 or not np.issubdtype(labels.dtype, np.integer):
        raise ValueError(f"labels must be a 1-D integer array, got {labels.dtype} "
                         f"{labels.shape}")
    if labels.size and (labels.min() < 0 or labels.max() >= scenario.num_intentions):
        raise ValueError(f"labels must lie in [0, {scenario.num_intentions}), got "
                         f"[{labels.min()}, {labels.max()}]")
    voices = _speakers(config, rng, split)
    audio, texts, speakers = [], [], []
    for label in labels:
        templates = scenario.templates_for(int(label))
        text = templates[rng.integers(len(templates))].format(
            keyword=scenario.intentions[label].keyword)
        v = voices[rng.integers(len(voices))]
        speech = _speak_jittered(text, v, config, rng)
        pad = (rng.uniform(*config.sentence_pad_s, size=2) * SAMPLE_RATE).astype(int)
        wave = np.concatenate([np.zeros(pad[0]), speech, np.zeros(pad[1])])
        kind = config.noise_kinds[rng.integers(len(config.noise_kinds))] \
            if config.noise_kinds else "white"
        snr = rng.uniform(*config.sentence_snr_db)
        wave += _scaled_noise(kind, len(wave), _rms_db(speech) - snr, config, rng)
        audio.append(_to_pcm(wave))
        texts.append(text)
        speakers.append(v.speaker)
    return Sentences(audio=tuple(audio), texts=np.asarray(texts, dtype=str),
                     speakers=np.asarray(speakers, dtype=str))


def _speak_jittered(text: str, v: _Voice, config, rng) -> np.ndarray:
    """One utterance of ``v`` at 16 kHz (float, trimmed), with prosody and level jitter."""
    pitch = v.pitch + rng.uniform(-1, 1) * config.pitch_jitter
    rate = v.rate + rng.uniform(-1, 1) * config.rate_jitter_wpm
    level = v.level_dbfs + rng.uniform(-1, 1) * config.level_jitter_db
    raw = speak(text, v.voice, pitch=pitch, pitch_range=v.pitch_range, rate=rate,
                seed=int(rng.integers(2**31 - 1)))
    speech = _trim(signal.resample_poly(raw / _FULL_SCALE, SAMPLE_RATE // 50,
                                        _ESPEAK_RATE // 50))
    return speech * 10 ** ((level - _rms_db(speech)) / 20)


def _check_config(config, scenario: Scenario) -> None:
    unknown = sorted(set(config.noise_kinds) - set(NOISE_KINDS))
    if unknown:
        raise ValueError(f"world speech config: noise_kinds {unknown} are not known; "
                         f"choose from {list(NOISE_KINDS)}")
    if config.repetitions < 1:
        raise ValueError("world speech config: repetitions must be ≥ 1")
    if config.noise_seconds * SAMPLE_RATE < CLIP_SAMPLES:
        raise ValueError("world speech config: noise_seconds must be ≥ 1 (a noise "
                         "recording must hold one clip)")
    _check_voices(config)
    keywords = {k.lower() for k in scenario.keywords}
    for text in config.babble_texts:
        spoken = set(re.findall(r"[a-z']+", text.lower()))
        if spoken & keywords:
            raise ValueError(f"world speech config: babble text {text!r} holds keywords "
                             f"{sorted(spoken & keywords)}; babble must be other speech")


# --- signal helpers --------------------------------------------------------------------


def _rms_db(x: np.ndarray) -> float:
    return 10 * np.log10(np.mean(np.square(x)) + 1e-20)


def _trim(x: np.ndarray, below_peak_db: float = 40.0) -> np.ndarray:
    """Cuts leading/trailing samples quieter than ``below_peak_db`` under the peak."""
    loud = np.flatnonzero(np.abs(x) > np.abs(x).max() * 10 ** (-below_peak_db / 20))
    return x[loud[0]:loud[-1] + 1] if loud.size else x


def _fit_to_clip(x: np.ndarray) -> np.ndarray:
    """Centres ``x`` in exactly one second (zero padding, or its central second)."""
    if len(x) >= CLIP_SAMPLES:
        start = (len(x) - CLIP_SAMPLES) // 2
        return x[start:start + CLIP_SAMPLES].copy()
    out = np.zeros(CLIP_SAMPLES)
    start = (CLIP_SAMPLES - len(x)) // 2
    out[start:start + len(x)] = x
    return out


def _to_pcm(x: np.ndarray) -> np.ndarray:
    return np.clip(np.round(x * _FULL_SCALE), -32768, 32767).astype(np.int16)


def _noise_recordings(config, rng) -> tuple[np.ndarray, np.ndarray]:
    """[B, L] int16 background-noise recordings and their [B] kinds."""
    kinds = [k for k in config.noise_kinds for _ in range(config.noise_per_kind)]
    length = int(round(config.noise_seconds * SAMPLE_RATE))
    noise = np.stack([_scaled_noise(k, length, config.noise_level_dbfs, config, rng)
                      for k in kinds]) if kinds else np.zeros((0, length))
    return _to_pcm(noise), np.asarray(kinds, dtype=str)


def _scaled_noise(kind: str, n: int, level_dbfs: float, config, rng) -> np.ndarray:
    """``n`` samples of noise ``kind`` with RMS ``level_dbfs``."""
    x = _noise(kind, n, config, rng)
    return x * 10 ** ((level_dbfs - _rms_db(x)) / 20)


def _noise(kind: str, n: int, config, rng) -> np.ndarray:
    """``n`` samples of one noise kind, at an arbitrary level.

    white: Gaussian. pink: white shaped to a 1/f power spectrum in the frequency domain.
    hum: mains hum, the fundamental and 7 harmonics with 1/h amplitudes (jittered) and
    random phases, over a white floor 30 dB down. babble: ``babble_talkers`` streams of
    ``babble_texts`` by ``babble_voices`` with random pauses, summed.
    """
    if kind == "white":
        return rng.standard_normal(n)
    if kind == "pink":
        spectrum = np.fft.rfft(rng.standard_normal(n))
        freqs = np.fft.rfftfreq(n)
        freqs[0] = freqs[1] if n > 1 else 1.0
        return np.fft.irfft(spectrum / np.sqrt(freqs), n)
    if kind == "hum":
        t = np.arange(n) / SAMPLE_RATE
        h = np.arange(1, 9)[:, None]
        amp = rng.uniform(0.5, 1.0, size=(8, 1)) / h
        phase = rng.uniform(0, 2 * np.pi, size=(8, 1))
        hum = np.sum(amp * np.sin(2 * np.pi * config.hum_hz * h * t + phase), axis=0)
        return hum + 10 ** (-30 / 20) * np.std(hum) * rng.standard_normal(n)
    if kind == "babble":
        out = np.zeros(n)
        for _ in range(config.babble_talkers):
            stream = [np.zeros(rng.integers(SAMPLE_RATE))]
            while sum(map(len, stream)) < n:
                v = _Voice(speaker="babble",
                           voice=config.babble_voices[rng.integers(len(config.babble_voices))],
                           pitch=rng.uniform(*config.pitch),
                           pitch_range=rng.uniform(*config.pitch_range),
                           rate=rng.uniform(*config.rate_wpm), level_dbfs=-20.0)
                text = config.babble_texts[rng.integers(len(config.babble_texts))]
                stream += [_speak_jittered(text, v, config, rng),
                           np.zeros(rng.integers(SAMPLE_RATE // 2))]
            out += np.concatenate(stream)[:n]
        return out
    raise ValueError(f"unknown noise kind {kind!r}; choose from {list(NOISE_KINDS)}")
