"""Who speaks in the simulated kitchen: one eSpeak voice per speaker, split by role.

A voice is identified by its eSpeak *variant* (the part after ``+``): keyword speakers,
calibration-sentence speakers and test-sentence speakers never share one, and babble
noise never uses a speaker's, so training, calibration and test never hear the same
voice.
"""

from __future__ import annotations

from typing import NamedTuple

from ml_collections import config_dict

# Who speaks the command sentences of each evaluation split (id prefix, voice fields).
HELD_OUT_SPLITS = ("test", "calibration")
_HELD_OUT = {"test": ("s", "sentence_female_voices", "sentence_male_voices"),
             "calibration": ("c", "calibration_female_voices", "calibration_male_voices")}
# Every list of speaker voices; no variant may occur twice among them.
SPEAKER_VOICE_FIELDS = ("female_voices", "male_voices", "sentence_female_voices",
                        "sentence_male_voices", "calibration_female_voices",
                        "calibration_male_voices")


class _Voice(NamedTuple):
    """One speaker's eSpeak voice and base prosody."""

    speaker: str      # speaker id
    voice: str        # eSpeak voice name, e.g. "en-us+f3"
    pitch: float      # eSpeak pitch 0-100
    pitch_range: float
    rate: float       # words per minute
    level_dbfs: float  # RMS of the speech


def speaker_voices(config: config_dict.ConfigDict, split: str | None = None
                   ) -> dict[str, str]:
    """The eSpeak voice of every speaker the config defines, by speaker id.

    Args:
      config: world speech section.
      split: ``"keywords"`` (``f00 …``, ``m00 …``), ``"test"`` (``sf00 …``) or
        ``"calibration"`` (``cf00 …``); ``None`` for all of them.

    Returns:
      speaker id -> voice name (e.g. ``"f03" -> "en+f4"``), in speaking order.

    >>> from jaxintent.world import speech
    >>> speech.speaker_voices(speech.default_config(), "calibration")["cm01"]
    'en-us+Hugo'
    """
    _check_voices(config)
    splits = ("keywords", *HELD_OUT_SPLITS) if split is None else (split,)
    out = {}
    for name in splits:
        for prefix, field, count in _speaker_groups(config, name):
            voices = config[field]
            for i in range(count):
                out[f"{prefix}{i:02d}"] = voices[i]
    return out


def voice_variant(voice: str) -> str:
    """The eSpeak variant of a voice name, which identifies the voice.

    The part after ``+``, lower-cased (eSpeak finds variant files case-insensitively on
    some file systems); ``""`` for an accent's own default voice.

    >>> voice_variant("en-gb-x-rp+Andy")
    'andy'
    """
    return voice.partition("+")[2].strip().lower()


def _speaker_groups(config, split: str) -> tuple[tuple[str, str, int], ...]:
    """(id prefix, voice-list field, number of speakers) per gender of one split."""
    if split == "keywords":
        return (("f", "female_voices", config.female_speakers),
                ("m", "male_voices", config.male_speakers))
    _check_split(split)
    prefix, female, male = _HELD_OUT[split]
    return ((f"{prefix}f", female, len(config[female])),
            (f"{prefix}m", male, len(config[male])))


def _speakers(config, rng, split: str) -> list[_Voice]:
    """The speakers of one split with their prosody, drawn once from ``rng``."""
    return [_style(speaker, voice, config, rng)
            for speaker, voice in speaker_voices(config, split).items()]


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
