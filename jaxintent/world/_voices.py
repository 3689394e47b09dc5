"""Who speaks in the simulated kitchen: one eSpeak voice per speaker, split by role.

A voice is identified by its eSpeak *variant* (the part after ``+``). Keyword speakers
(``f00 …``, ``m00 …``) say the training clips; the command sentences are spoken by one
pool of held-out voices (``hf00 …``, ``hm00 …``), which no keyword speaker shares a
variant with. :func:`partition_voices` splits that pool at random, per gender, into a
calibration half and a test half, so that the two sides are exchangeable under the draw
(the assumption the Learn-then-Test risk guarantee of the gates rests on) and training,
calibration and test never hear the same voice. Babble noise never uses a speaker's
variant.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
from ml_collections import config_dict

# The evaluation splits whose command sentences the held-out pool speaks.
HELD_OUT_SPLITS = ("test", "calibration")
# The held-out pool, per gender: (speaker-id prefix, voice-list field).
_POOL = (("hf", "held_out_female_voices"), ("hm", "held_out_male_voices"))
# Every list of speaker voices; no variant may occur twice among them.
SPEAKER_VOICE_FIELDS = ("female_voices", "male_voices", "held_out_female_voices",
                        "held_out_male_voices")


class VoicePartition(NamedTuple):
    """Which held-out speakers speak the calibration and which the test sentences.

    Drawn per seed by :func:`partition_voices`; the two sides are disjoint and together
    hold the whole pool.
    """

    calibration: tuple[str, ...]  # sorted speaker ids, e.g. ("hf01", "hm03", …)
    test: tuple[str, ...]         # sorted speaker ids, the rest of the pool


class _Voice(NamedTuple):
    """One speaker's eSpeak voice and base prosody."""

    speaker: str      # speaker id
    voice: str        # eSpeak voice name, e.g. "en-us+f3"
    pitch: float      # eSpeak pitch 0-100
    pitch_range: float
    rate: float       # words per minute
    level_dbfs: float  # RMS of the speech


def speaker_voices(config: config_dict.ConfigDict, split: str | None = None,
                   partition: VoicePartition | None = None) -> dict[str, str]:
    """The eSpeak voice of every speaker the config defines, by speaker id.

    Args:
      config: world speech section.
      split: ``"keywords"`` (``f00 …``, ``m00 …``), ``"calibration"`` or ``"test"``
        (that side of ``partition``: ``hf…``, ``hm…`` ids of the held-out pool); ``None``
        for every speaker (the keyword speakers, then the whole pool, ``hf00 …`` and
        ``hm00 …``, whose voices do not depend on a partition).
      partition: the held-out pool's split (:func:`partition_voices`); required for
        ``"calibration"`` and ``"test"``, ignored otherwise.

    Returns:
      speaker id -> voice name (e.g. ``"f03" -> "en+f4"``), in speaking order.

    >>> from jaxintent.world import speech
    >>> speech.speaker_voices(speech.default_config())["hm01"]
    'en+travis'
    """
    _check_voices(config)
    if split not in (None, "keywords", *HELD_OUT_SPLITS):
        raise ValueError(f"speaker_voices: split must be 'keywords', 'calibration', 'test' "
                         f"or None (every speaker), got {split!r}")
    if split in HELD_OUT_SPLITS:
        if partition is None:
            raise ValueError(f"speaker_voices: split {split!r} needs a partition of the "
                             "held-out voices (partition_voices, or "
                             "jaxintent.world.voice_partition)")
        pool = _pool_voices(config)
        unknown = sorted(set(partition.calibration + partition.test) - set(pool))
        if unknown:
            raise ValueError(f"speaker_voices: partition names {unknown}, which are not "
                             f"speakers of the config's held-out pool ({sorted(pool)})")
        return {speaker: pool[speaker] for speaker in getattr(partition, split)}
    out: dict[str, Any] = {}
    for prefix, field, count in (("f", "female_voices", config.female_speakers),
                                 ("m", "male_voices", config.male_speakers)):
        out.update((f"{prefix}{i:02d}", config[field][i]) for i in range(count))
    return out if split == "keywords" else {**out, **_pool_voices(config)}


def partition_voices(config: config_dict.ConfigDict, rng: np.random.Generator
                     ) -> VoicePartition:
    """Splits the held-out pool at random into calibration and test speakers.

    Stratified by gender: each gender's pool (``held_out_female_voices``,
    ``held_out_male_voices``) is shuffled with ``rng`` and cut in half, calibration taking
    ``floor(n / 2)`` and test the rest, so both sides hold about the same mix of women and
    men and, under the draw, are exchangeable.

    Args:
      config: world speech section.
      rng: the only source of randomness (one permutation per gender, women first).

    Returns:
      the partition, each side's speaker ids sorted.

    >>> import numpy as np
    >>> from jaxintent.world import speech
    >>> p = speech.partition_voices(speech.default_config(), np.random.default_rng(0))
    >>> len(p.calibration), len(p.test), set(p.calibration) & set(p.test)
    (10, 10, set())
    """
    _check_voices(config)
    calibration, test = [], []
    for prefix, field in _POOL:
        order = rng.permutation(len(config[field]))
        half = len(order) // 2
        calibration += [f"{prefix}{i:02d}" for i in order[:half]]
        test += [f"{prefix}{i:02d}" for i in order[half:]]
    return VoicePartition(tuple(sorted(calibration)), tuple(sorted(test)))


def voice_variant(voice: str) -> str:
    """The eSpeak variant of a voice name, which identifies the voice.

    The part after ``+``, lower-cased (eSpeak finds variant files case-insensitively on
    some file systems); ``""`` for an accent's own default voice.

    >>> voice_variant("en-gb-x-rp+Andy")
    'andy'
    """
    return voice.partition("+")[2].strip().lower()


def _pool_voices(config) -> dict[str, str]:
    """Every held-out pool speaker's voice: ``hf00 …`` then ``hm00 …``, by position."""
    return {f"{prefix}{i:02d}": voice for prefix, field in _POOL
            for i, voice in enumerate(config[field])}


def _speakers(config, rng, split: str, partition: VoicePartition) -> list[_Voice]:
    """One side's held-out speakers with their prosody, drawn once from ``rng``."""
    return [_style(speaker, voice, config, rng)
            for speaker, voice in speaker_voices(config, split, partition).items()]


def _keyword_speakers(config, rng) -> list[list[_Voice]]:
    """Every keyword speaker's speaking styles, drawn once from ``rng``.

    A keyword speaker keeps its voice variant (its vocal tract, which identifies it)
    through ``styles_per_speaker`` styles, each with a prosody of its own (pitch, pitch
    range, rate, level); the first style speaks in the voice's listed accent, the others
    in an accent drawn from ``accents``. Training speakers thus span accents and
    prosodies without sharing a variant with any held-out voice.
    """
    out = []
    for speaker, voice in speaker_voices(config, "keywords").items():
        variant = voice.partition("+")[2]
        styles = [_style(speaker, voice, config, rng)]
        for _ in range(config.styles_per_speaker - 1):
            accent = config.accents[rng.integers(len(config.accents))]
            styles.append(_style(speaker, f"{accent}+{variant}" if variant else accent,
                                 config, rng))
        out.append(styles)
    return out


def _style(speaker: str, voice: str, config, rng) -> _Voice:
    return _Voice(speaker=speaker, voice=voice, pitch=rng.uniform(*config.pitch),
                  pitch_range=rng.uniform(*config.pitch_range),
                  rate=rng.uniform(*config.rate_wpm), level_dbfs=rng.uniform(*config.level_dbfs))


def _check_split(split: str) -> None:
    if split not in HELD_OUT_SPLITS:
        raise ValueError(f"split must be one of {list(HELD_OUT_SPLITS)} (the held-out "
                         f"sentence speakers), got {split!r}")


def _check_voices(config) -> None:
    """Every speaker has a voice, and no two speakers or babble talkers share a variant."""
    for field in SPEAKER_VOICE_FIELDS:
        if not config[field]:
            raise ValueError(f"world speech config: {field} must name at least one voice")
    sizes = [len(config[field]) for _, field in _POOL]
    if all(n < 2 for n in sizes):
        # Each gender's pool is halved, calibration taking the smaller half.
        raise ValueError(
            f"world speech config: held_out_female_voices and held_out_male_voices name "
            f"{sizes[0]} and {sizes[1]} voices; the calibration and the test sentences need "
            "a held-out speaker each, so one of them must name at least 2")
    for count, field in (("female_speakers", "female_voices"), ("male_speakers", "male_voices")):
        if config[count] < 1:
            raise ValueError(f"world speech config: {count} must be ≥ 1")
        if config[count] > len(config[field]):
            raise ValueError(
                f"world speech config: {count} = {config[count]} exceeds the "
                f"{len(config[field])} voices of {field}; every keyword speaker needs a "
                "voice of its own (add voices or lower the count)")
    if config.styles_per_speaker < 1:
        raise ValueError("world speech config: styles_per_speaker must be ≥ 1")
    if config.styles_per_speaker > 1 and not config.accents:
        raise ValueError("world speech config: styles_per_speaker > 1 needs accents")
    owner: dict[str, tuple[str, str]] = {}
    for field in SPEAKER_VOICE_FIELDS:
        for voice in config[field]:
            variant = voice_variant(voice)
            if variant in owner:
                other_field, other = owner[variant]
                raise ValueError(
                    f"world speech config: {field} voice {voice!r} has the variant "
                    f"{variant or '(default)'!r} of {other_field} voice {other!r}; no two "
                    "speakers may share a voice variant (it would join the splits)")
            owner[variant] = (field, voice)
    for voice in config.babble_voices:
        if voice_variant(voice) in owner:
            other_field, other = owner[voice_variant(voice)]
            raise ValueError(
                f"world speech config: babble_voices voice {voice!r} has the variant of "
                f"{other_field} voice {other!r}; babble must come from voices no speaker has")
    if "babble" in config.noise_kinds and not config.babble_voices:
        raise ValueError("world speech config: babble noise needs babble_voices")
