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

Parallel synthesis: the generators take ``workers`` (``None``: ``$JAXINTENT_WORKERS``, else
the number of CPUs; 1: all in this process) and give the same bytes for any number. They
draw every utterance's parameters from ``rng`` in the serial order and let worker
processes speak them (``jaxintent.world._pool``); where a draw depends on a waveform
(a sentence's noise floor is as long as the sentence; a babble talker speaks until its
stream is full), the draws after it wait for that waveform, so those sentences are spoken
one after the other while the isolated words are spoken beside them.

Speakers and splits: keyword speakers are ``f00 …`` (``female_speakers`` of the female
voices) and ``m00 …`` (``male_speakers`` of the male voices), each talking in
``styles_per_speaker`` styles (prosody and accent) with its own voice variant; they say
the keywords and unknown words alone and, for sentence-aware training, command sentences
cut into windows at eSpeak's word boundaries. The keyword spotter splits them 80/10/10
into train/dev/test by the hash of the id. Command sentences are spoken only by one pool
of held-out speakers, which never say a keyword clip: ``hf00 …`` (``held_out_female_voices``)
and ``hm00 …`` (``held_out_male_voices``). Each seed splits that pool at random into
calibration and test speakers (:func:`partition_voices`, stratified by gender: half of each
gender's pool to either side), so the multimodal test set measures generalisation to
speakers that neither the classifiers nor the fusion calibration have heard, and the
calibration and the test speakers are exchangeable under the draw (as the Learn-then-Test
risk guarantee of the gates assumes; two fixed, differently hard sets of voices are not).
A voice is identified by its eSpeak *variant* (the part after ``+``: the same variant in
another accent is the same vocal tract): every speaker of the world has a variant of its
own (:func:`speaker_voices`), and babble noise is spoken by variants that are no speaker's.

Women's variants run out first: of eSpeak's 18, 9 are keyword speakers, 4 are held out and
4 talk in the babble, so the pool is 4 women and 16 men, 12 of the men taken from the
keyword voices. The default config's 20 male keyword speakers still fit in the 29 male
keyword voices left; ``configs/paper.py``, which takes every keyword voice, has 29 male
keyword speakers instead of 41: fewer training voices, for held-out sides of 10 speakers
each instead of 4.
"""

from __future__ import annotations

import copy
import functools
import re
from typing import NamedTuple

import numpy as np
from ml_collections import config_dict

from jaxintent.data.types import SAMPLE_RATE, KeywordClips, Sentences
from jaxintent.scenario import Scenario
from jaxintent.world import _pool
from jaxintent.world._espeak import speak  # noqa: F401 -- re-exported
from jaxintent.world._signals import (  # noqa: F401 -- CLIP_SAMPLES, NOISE_KINDS re-exported
    CLIP_SAMPLES,
    NOISE_KINDS,
    _fit_to_clip,
    _noise_draws,
    _noise_from,
    _noise_recordings,
    _prosody,
    _rms_db,
    _scaled,
    _to_pcm,
)
from jaxintent.world._voices import (  # noqa: F401 -- public names re-exported here
    HELD_OUT_SPLITS,
    SPEAKER_VOICE_FIELDS,
    VoicePartition,
    _check_split,
    _check_voices,
    _keyword_speakers,
    _speakers,
    _Voice,
    partition_voices,
    speaker_voices,
    voice_variant,
)

# Keyword speakers' voices: eSpeak variants whose median F0 on "tomato" (default
# pitch) measured 160-250 Hz (female) and 78-130 Hz (male), spread over the English
# accents so that speakers differ in pronunciation as well as in voice. Left out:
# variants of the held-out and babble voices (HELD_OUT_*_VOICES, ``babble_voices``);
# near-copies within a family (iven2-4, klatt2-6, edward2, Gene2, mike2, RicishayMax2-3:
# one of each is kept; steph3, AnxiousAndy and anikaRobot copy a held-out or babble
# voice); whispering, robotic and effect voices (whisper, croak, Demonic, robosoft*,
# UniRobot, Tweaky, Mr serious, fast); and Reed, whose samples depend on what was spoken
# before even from a fresh library (tests/world). Women's variants run out first: of
# eSpeak's 18, 4 are held out for the command sentences and 4 talk in the babble.
FEMALE_VOICES = ("en-us+f1", "en-us+f2", "en-gb-x-rp+f3", "en+f4", "en-us+f5",
                 "en-gb-scotland+Andrea", "en-029+Annie", "en-us+belinda", "en-us-nyc+Nguyen")
MALE_VOICES = ("en-us+m1", "en+m2", "en-gb-x-rp+m3", "en-us+m4", "en-gb-scotland+m5",
               "en-us+m6", "en-029+m7", "en-us-nyc+Lee", "en+Alex", "en-gb-x-rp+adam",
               "en-us+benjamin", "en-gb-x-gbclan+boris", "en+david", "en-029+Denis",
               "en-us+Diogo", "en-gb-scotland+ed", "en-gb-x-rp+edward", "en-us+Gene",
               "en+gustave", "en-gb-x-gbcwmd+Henrique", "en-us+ian", "en-us-nyc+iven",
               "en+Jacky", "en-gb-x-rp+klatt", "en-029+Mario", "en-us+marcelo",
               "en-gb-scotland+max", "en+Michael", "en-us+Mike")
# Held-out voices: the one pool that speaks the command sentences (never a keyword clip),
# split per seed into calibration and test speakers (``partition_voices``). The 4 women's
# and the first 4 men's are the voices that spoke the fixed test and calibration sentences
# before the pool; the other 12 men's are the last 12 keyword voices in the list, taken by
# position, not by how easy they are to recognise. So each side holds 2 women and 8 men.
# The trade: keyword voices fall from 41 to 29 men's; the default's 20 male keyword
# speakers still fit, ``configs/paper.py`` (every keyword voice) drops to 29.
HELD_OUT_FEMALE_VOICES = ("en-us+linda", "en-gb-x-rp+steph", "en-gb-scotland+grandma",
                          "en-us+shelby")
HELD_OUT_MALE_VOICES = ("en-us+Andy", "en+travis", "en-gb-x-rp+john", "en-us+Hugo",
                        "en-gb-x-gbclan+miguel", "en-us+norbert", "en+pablo",
                        "en-gb-x-rp+paul", "en-us+pedro", "en-us-nyc+quincy",
                        "en-gb-x-gbcwmd+rob", "en-us+robert", "en-029+sandro", "en+Storm",
                        "en-gb-scotland+victor", "en-us+grandpa")


def default_config() -> config_dict.ConfigDict:
    """World parameters for the simulated speakers, each with the reason for its value."""
    c = config_dict.ConfigDict()
    # Keyword speakers' voices (see FEMALE_VOICES, MALE_VOICES).
    c.female_voices = list(FEMALE_VOICES)
    c.male_voices = list(MALE_VOICES)
    # Keyword speaker i of a gender speaks with voice i: every speaker has a variant of
    # its own, so a speaker-disjoint split of the clips is also voice-disjoint. All the
    # women's voices; men's about twice as many (the rest serve larger configs).
    c.female_speakers = 9
    c.male_speakers = 20
    # Each keyword speaker talks in this many styles: prosody drawn per style, the first
    # in the voice's own accent, the others in one of ``accents`` (same vocal tract).
    c.styles_per_speaker = 3
    c.accents = ["en", "en-us", "en-gb-x-rp", "en-gb-scotland", "en-029", "en-us-nyc",
                 "en-gb-x-gbclan", "en-gb-x-gbcwmd"]
    # One pool of held-out voices for the command sentences (never in a keyword clip),
    # split at random per seed, half of each gender to either side, into calibration and
    # test speakers (see HELD_OUT_*_VOICES): fusion weights and gate thresholds are fitted
    # on speakers the test set does not contain, yet drawn from the same pool, so
    # calibration and test are exchangeable. Speaker ids hf00 …, hm00 … by position.
    c.held_out_female_voices = list(HELD_OUT_FEMALE_VOICES)
    c.held_out_male_voices = list(HELD_OUT_MALE_VOICES)
    # Per speaker and word. The world issue asked for 10 with 16 speakers; 30 speakers in
    # 3 styles span far more of the voice space. 3 repetitions with 54 training sentences
    # (below) is the recipe re-selected on the exchangeable validation voices (the speech
    # study, results/diagnosis/speech/study/: largest mean validation sentence accuracy
    # over 3 seeds, over 5 repetitions with 36 or 18 sentences).
    c.repetitions = 3
    # Command sentences of the keyword speakers (each intention's templates in turn),
    # cut into one-second windows for sentence-aware training: the window centred on the
    # keyword is a keyword clip heard within a sentence, the windows just before and
    # after it (where there is enough speech) are "unknown" clips of the carrier words.
    # 54, with 3 repetitions (above; experiments/speech_study.py).
    c.training_sentences = 54
    c.carrier_min_s = 0.25  # speech a carrier window must hold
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
                        rng: np.random.Generator, *, workers: int | None = None
                        ) -> KeywordClips:
    """Keywords and unknown words from every keyword speaker, alone and in sentences.

    Assumptions: each word is spoken alone (no carrier phrase), trimmed of eSpeak's
    leading/trailing silence and centred in exactly one second (a word longer than a
    second, which the default rates never produce, is cut to its central second); its
    RMS is the speaker's level ± jitter; repetitions take the speaker's styles in turn;
    each clip carries a noise floor (white, pink or hum) at ``keyword_snr_db``. Besides,
    each speaker says ``training_sentences`` command sentences (intentions in turn, a
    random template and style each) in the same room, from which the one-second windows
    centred on the keyword, and just before and after it where they hold at least
    ``carrier_min_s`` of speech, are cut at eSpeak's own word boundaries: the keyword
    window carries the keyword, a carrier window the carrier words it covers (an unknown
    word to the spotter). Noise recordings are independent of the clips.

    Args:
      scenario: supplies the keywords, ``unknown_words`` and the sentence templates.
      config: ``default_config()``-shaped world speech section.
      rng: the only source of randomness.
      workers: processes that speak (module docstring); the clips do not depend on it.

    Returns:
      ``KeywordClips`` with ``(female_speakers + male_speakers) * repetitions * n_words``
      isolated clips, ordered by speaker, word, repetition, then the sentence windows
      (``in_sentence`` True), ordered by speaker and sentence; ``noise`` is
      ``[len(noise_kinds) * noise_per_kind, noise_seconds * 16000]``.
    """
    _check_config(config, scenario)
    words = scenario.keywords + tuple(scenario.unknown_words)
    speakers = _keyword_speakers(config, rng)
    utterances, spoken, who = [], [], []
    for styles in speakers:
        for word in words:
            for r in range(config.repetitions):
                utterances.append(_prosody(word, styles[r % len(styles)], config, rng,
                                           studio=True))
                spoken.append(word)
                who.append(styles[0].speaker)
    with _pool.session(workers) as synth:
        # The words' draws do not wait for their waveforms, the sentences' do: the words
        # are spoken in the background, their noise floors made from saved draws at the end.
        said = synth.map(utterances, chunksize=2)
        low, high = config.keyword_snr_db
        floor_snr = rng.uniform(low, high, size=len(utterances))
        floors = []
        for _ in utterances:
            kind = ("white", "pink", "hum")[rng.integers(3)]
            floors.append((kind, copy.deepcopy(rng)))
            _noise_draws(kind, CLIP_SAMPLES, config, rng)
        noise, kinds = _noise_recordings(config, rng, synth)
        windows, window_words, window_who = _sentence_windows(scenario, config, speakers,
                                                              rng, synth)
        audio = np.stack([_fit_to_clip(speech) for speech, _ in said])
    for clip, snr, (kind, replay) in zip(audio, floor_snr, floors, strict=True):
        floor = _noise_from(kind, CLIP_SAMPLES, config,
                            _noise_draws(kind, CLIP_SAMPLES, config, replay))
        clip += _scaled(floor, _rms_db(clip[np.abs(clip) > 0]) - snr)
    isolated = len(audio)
    return KeywordClips(
        audio=_to_pcm(np.concatenate([audio, windows])),
        words=np.asarray(spoken + window_words, dtype=str),
        speakers=np.asarray(who + window_who, dtype=str), noise=noise, noise_kinds=kinds,
        in_sentence=(np.arange(isolated + len(windows)) >= isolated) if len(windows) else None)


def _sentence_windows(scenario: Scenario, config, speakers, rng, synth=_pool.INLINE):
    """The keyword speakers' training-sentence windows: ``([n, CLIP] float, words, ids)``.

    A sentence's noise floor is drawn as long as its recording, so the next sentence's
    draws wait for this one's waveform: the sentences are spoken one at a time (a chain),
    each one's floor and windows made while the next is spoken.
    """
    out, words, who = [], [], []
    pad = CLIP_SAMPLES  # room noise all round: no window reaches past the recording

    def cut(keyword, tokens, speaker, speech, spans, kind, level, draws):
        wave = np.concatenate([np.zeros(pad), speech, np.zeros(pad)])
        wave += _scaled(_noise_from(kind, len(wave), config, draws), level)
        k = tokens.index(keyword)
        start, end = spans[k] + pad
        centre = (start + end) // 2
        cuts = [(centre - CLIP_SAMPLES // 2, keyword)]
        least = int(config.carrier_min_s * SAMPLE_RATE)
        if k > 0 and start - pad >= least:  # the window that ends where the keyword starts
            cuts.append((start - CLIP_SAMPLES, " ".join(tokens[:k])))
        if k + 1 < len(tokens) and pad + len(speech) - end >= least:
            cuts.append((end, " ".join(tokens[k + 1:])))
        for first, said in cuts:
            out.append(wave[first:first + CLIP_SAMPLES])
            words.append(said)
            who.append(speaker)

    finish = None  # the previous sentence's windows, made while this one is spoken
    with synth.chain():
        for styles in speakers:
            for i in range(config.training_sentences):
                text, keyword = _command_text(scenario, i % scenario.num_intentions, rng)
                v = styles[rng.integers(len(styles))]
                said = synth.submit(_prosody(text, v, config, rng, studio=True))
                if finish is not None:
                    finish()
                speech, spans, tokens = _words_of(said, text)
                kind = ("white", "pink", "hum")[rng.integers(3)]
                level = _rms_db(speech) - rng.uniform(*config.keyword_snr_db)
                draws = _noise_draws(kind, len(speech) + 2 * pad, config, rng)
                finish = functools.partial(cut, keyword, tokens, v.speaker, speech, spans,
                                           kind, level, draws)
    if finish is not None:
        finish()
    return (np.stack(out) if out else np.zeros((0, CLIP_SAMPLES))), words, who


def synthesize_noise(scenario: Scenario, config: config_dict.ConfigDict,
                     rng: np.random.Generator, *, workers: int | None = None
                     ) -> tuple[np.ndarray, np.ndarray]:
    """Background-noise recordings alone, as ``synthesize_keywords`` makes its ``noise``.

    ``noise_per_kind`` recordings of each of ``noise_kinds``, ``noise_seconds`` long at
    ``noise_level_dbfs``. Called with a stream of its own (see
    :func:`jaxintent.world.evaluation_noise`) it gives recordings apart from the training
    ones, of the same kinds and level, for degrading evaluation episodes.

    Args:
      scenario: checks that no babble text holds a keyword.
      config: world speech section.
      rng: the only source of randomness.
      workers: processes that speak the babble (module docstring); no byte depends on it.

    Returns:
      ``(noise, kinds)``: [B, L] int16 recordings and their [B] kind names.
    """
    _check_config(config, scenario)
    with _pool.session(workers) as synth:
        return _noise_recordings(config, rng, synth)


class Commands(NamedTuple):
    """Command sentences with the moment each one's keyword begins."""

    sentences: Sentences
    keyword_onsets: np.ndarray  # [E] s from each recording's first sample to its keyword's


def synthesize_sentences(scenario: Scenario, config: config_dict.ConfigDict,
                         labels: np.ndarray, rng: np.random.Generator, *,
                         split: str = "test", partition: VoicePartition,
                         workers: int | None = None) -> Sentences:
    """One command sentence per label, spoken by one split's held-out speakers.

    Assumptions: the template is drawn uniformly from ``scenario.templates_for(label)``
    and the speaker uniformly from the split's side of ``partition`` (``hf…``, ``hm…``
    speakers of the held-out pool, ``held_out_*_voices``; none of them says a keyword
    clip); a sentence is one eSpeak
    utterance (so the keyword is coarticulated with its neighbours, unlike the isolated
    training words), with ``sentence_pad_s`` of silence either side and a kitchen noise
    floor of any kind (babble included) at ``sentence_snr_db``.

    Args:
      scenario: supplies keywords and templates.
      config: world speech section.
      labels: [E] intention indices.
      rng: the only source of randomness.
      split: whose voices speak: ``"test"`` or ``"calibration"`` (``HELD_OUT_SPLITS``).
      partition: which held-out speakers are on which side (:func:`partition_voices`;
        a world dataset's is ``jaxintent.world.voice_partition(config, seed)``).
      workers: processes that speak (module docstring); no byte depends on it.

    Returns:
      ``Sentences`` with one int16 16 kHz waveform per label (lengths differ).
    """
    return synthesize_commands(scenario, config, labels, rng, split=split,
                               partition=partition, workers=workers).sentences


def synthesize_commands(scenario: Scenario, config: config_dict.ConfigDict,
                        labels: np.ndarray, rng: np.random.Generator, *,
                        split: str = "test", partition: VoicePartition,
                        workers: int | None = None) -> Commands:
    """:func:`synthesize_sentences` (the same bytes from the same ``rng``), with where in
    each recording its keyword begins, by eSpeak NG's word boundaries (for placing the
    sentence on an episode's clock, :mod:`jaxintent.world.timeline`).

    A sentence's noise floor (babble too) is as long as its recording, so the sentences
    are spoken one at a time, each one's floor mixed in while the next is spoken."""
    _check_config(config, scenario)
    _check_split(split)
    labels = np.asarray(labels)
    if labels.ndim != 1 or not np.issubdtype(labels.dtype, np.integer):
        raise ValueError(f"labels must be a 1-D integer array, got {labels.dtype} "
                         f"{labels.shape}")
    if labels.size and (labels.min() < 0 or labels.max() >= scenario.num_intentions):
        raise ValueError(f"labels must lie in [0, {scenario.num_intentions}), got "
                         f"[{labels.min()}, {labels.max()}]")
    voices = _speakers(config, rng, split, partition)
    audio, texts, speakers, onsets = [], [], [], []

    def mix(speech, pad, kind, level, draws):
        wave = np.concatenate([np.zeros(pad[0]), speech, np.zeros(pad[1])])
        wave += _scaled(_noise_from(kind, len(wave), config, draws), level)
        audio.append(_to_pcm(wave))

    finish = None  # the previous sentence's noise floor, mixed in while this one is spoken
    with _pool.session(workers) as synth, synth.chain():
        for label in labels:
            text, keyword = _command_text(scenario, label, rng)
            v = voices[rng.integers(len(voices))]
            said = synth.submit(_prosody(text, v, config, rng))
            if finish is not None:
                finish()
            speech, spans, tokens = _words_of(said, text)
            shortest, longest = config.sentence_pad_s
            pad = (rng.uniform(shortest, longest, size=2) * SAMPLE_RATE).astype(int)
            kind = config.noise_kinds[rng.integers(len(config.noise_kinds))] \
                if config.noise_kinds else "white"
            level = _rms_db(speech) - rng.uniform(*config.sentence_snr_db)
            draws = _noise_draws(kind, pad[0] + len(speech) + pad[1], config, rng, synth)
            finish = functools.partial(mix, speech, pad, kind, level, draws)
            texts.append(text)
            speakers.append(v.speaker)
            onsets.append((pad[0] + spans[tokens.index(keyword), 0]) / SAMPLE_RATE)
    if finish is not None:
        finish()
    return Commands(Sentences(audio=tuple(audio), texts=np.asarray(texts, dtype=str),
                              speakers=np.asarray(speakers, dtype=str)),
                    np.asarray(onsets, np.float64))


def _command_text(scenario: Scenario, label, rng: np.random.Generator) -> tuple[str, str]:
    """A command for intention ``label`` (a template drawn uniformly) and its keyword."""
    templates = scenario.templates_for(int(label))
    keyword = scenario.intentions[int(label)].keyword
    return templates[rng.integers(len(templates))].format(keyword=keyword), keyword


def _words_of(said, text: str):
    """A spoken sentence's ``(waveform, word spans, words)`` from its pending synthesis,
    with eSpeak NG's word count checked against the text's (the keyword is found by it)."""
    speech, spans = said.result()
    tokens = text.split()
    if len(spans) != len(tokens):
        raise RuntimeError(f"eSpeak NG reported {len(spans)} words for {text!r} "
                           f"({len(tokens)} words); cannot find the keyword")
    return speech, spans, tokens


def _check_config(config, scenario: Scenario) -> None:
    unknown = sorted(set(config.noise_kinds) - set(NOISE_KINDS))
    if unknown:
        raise ValueError(f"world speech config: noise_kinds {unknown} are not known; "
                         f"choose from {list(NOISE_KINDS)}")
    if config.repetitions < 1:
        raise ValueError("world speech config: repetitions must be ≥ 1")
    if config.training_sentences < 0:
        raise ValueError("world speech config: training_sentences must be ≥ 0")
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
