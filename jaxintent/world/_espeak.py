"""eSpeak NG through ``ctypes``: one utterance per freshly loaded copy of the library.

Why each utterance reloads the library (eSpeak NG keeps state between utterances in
static variables that ``espeak_Terminate`` does not reset) is told in
:mod:`jaxintent.world.speech`, which exports :func:`speak` from here. :func:`utter` turns
one drawn :class:`Utterance` into the world's 16 kHz speech; run as a script, this module
is a synthesis worker of :mod:`jaxintent.world._pool` (:func:`_serve`), which is why it
imports nothing of ``jaxintent`` (whose ``__init__`` loads JAX).
"""

from __future__ import annotations

import _ctypes
import ctypes
import os
from typing import NamedTuple

import espeakng_loader
import numpy as np
from scipy.signal import resample_poly

_ESPEAK_RATE = 22_050  # Hz, the rate eSpeak NG speaks at
SAMPLE_RATE = 16_000  # Hz, jaxintent.data.types.SAMPLE_RATE (not imported: see above)
_FULL_SCALE = 32_768.0
_STUDIO_PEAK = 10 ** (-1 / 20)  # training recordings' peak at most -1 dBFS
_AUDIO_OUTPUT_SYNCHRONOUS = 2
_INITIALIZE_DONT_EXIT = 0x8000
_POS_CHARACTER = 1
_RATE, _VOLUME, _PITCH, _RANGE = 1, 2, 3, 4
_EVENT_LIST_TERMINATED, _EVENT_WORD, _EVENT_END = 0, 1, 5


class _Event(ctypes.Structure):
    """eSpeak NG's ``espeak_EVENT`` (speak_lib.h); ``sample`` counts samples spoken."""

    _fields_ = [("type", ctypes.c_int), ("unique_identifier", ctypes.c_uint),
                ("text_position", ctypes.c_int), ("length", ctypes.c_int),
                ("audio_position", ctypes.c_int), ("sample", ctypes.c_int),
                ("user_data", ctypes.c_void_p), ("id", ctypes.c_int64)]


_SYNTH_CALLBACK = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.POINTER(ctypes.c_short), ctypes.c_int,
                                   ctypes.POINTER(_Event))


def speak(text: str, voice: str, *, pitch: float = 50, pitch_range: float = 50,
          rate: float = 175, seed: int = 0) -> np.ndarray:
    """Speaks ``text`` with eSpeak NG; a pure function of its arguments.

    Args:
      text: what to say (plain text).
      voice: eSpeak voice name, accent plus optional variant (``"en-us+f3"``).
      pitch: base pitch, 0-100 (50 is the voice's own).
      pitch_range: pitch range (intonation), 0-100.
      rate: speaking rate in words per minute (80-450).
      seed: eSpeak's random seed (breath and Klatt noise sources).

    Returns:
      [T] int16 samples at 22,050 Hz.
    """
    return speak_words(text, voice, pitch=pitch, pitch_range=pitch_range, rate=rate,
                       seed=seed)[0]


def speak_words(text: str, voice: str, *, pitch: float = 50, pitch_range: float = 50,
                rate: float = 175, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """:func:`speak`, with where each word was spoken (eSpeak's own word events).

    Returns:
      ``(samples [T] int16 at 22,050 Hz, spans [W, 2])``: for each word of ``text`` in
      order, its first sample and the first sample of what follows it (the next word, or
      the end of speech); a pause before the next word counts to the word.
    """
    lib = ctypes.CDLL(espeakng_loader.get_library_path(), mode=ctypes.RTLD_LOCAL)
    chunks: list[np.ndarray] = []
    starts: list[int] = []
    end = [None]

    @_SYNTH_CALLBACK
    def collect(wav, n, events):
        if n > 0:
            chunks.append(np.ctypeslib.as_array(wav, (n,)).copy())
        i = 0
        while events[i].type != _EVENT_LIST_TERMINATED:
            if events[i].type == _EVENT_WORD:
                starts.append(events[i].sample)
            elif events[i].type == _EVENT_END:
                end[0] = events[i].sample
            i += 1
        return 0

    try:
        lib.espeak_Initialize.argtypes = [ctypes.c_int, ctypes.c_int, ctypes.c_char_p,
                                          ctypes.c_int]
        lib.espeak_Synth.argtypes = [ctypes.c_char_p, ctypes.c_size_t, ctypes.c_uint,
                                     ctypes.c_int, ctypes.c_uint, ctypes.c_uint,
                                     ctypes.c_void_p, ctypes.c_void_p]
        lib.espeak_ng_SetRandSeed.argtypes = [ctypes.c_long]
        data = espeakng_loader.get_data_path().encode()
        if lib.espeak_Initialize(_AUDIO_OUTPUT_SYNCHRONOUS, 0, data,
                                 _INITIALIZE_DONT_EXIT) != _ESPEAK_RATE:
            raise RuntimeError(f"eSpeak NG failed to initialise from {data.decode()}")
        lib.espeak_SetSynthCallback(collect)
        if lib.espeak_SetVoiceByName(voice.encode()) != 0:
            raise ValueError(f"eSpeak NG has no voice {voice!r} (accent such as 'en-us', "
                             "optionally '+variant' such as 'en-us+f3')")
        for parameter, value in ((_RATE, rate), (_PITCH, pitch), (_RANGE, pitch_range),
                                 (_VOLUME, 100)):
            lib.espeak_SetParameter(parameter, int(round(value)), 0)
        lib.espeak_ng_SetRandSeed(seed)
        encoded = text.encode() + b"\0"
        if lib.espeak_Synth(encoded, len(encoded), 0, _POS_CHARACTER, 0, 0, None, None):
            raise RuntimeError(f"eSpeak NG failed to speak {text!r}")
        lib.espeak_Terminate()
    finally:
        _unload(lib)
    audio = np.concatenate(chunks) if chunks else np.zeros(0, np.int16)
    bounds = [*starts, len(audio) if end[0] is None else min(end[0], len(audio))]
    return audio, np.stack([bounds[:-1], bounds[1:]], axis=-1).reshape(-1, 2).astype(np.int64)


class Utterance(NamedTuple):
    """What :func:`utter` says and how: everything drawn for one utterance."""

    text: str
    voice: str          # eSpeak voice name, as for speak()
    pitch: float        # 0-100
    pitch_range: float  # 0-100
    rate: float         # words per minute
    seed: int           # eSpeak's random seed
    level_dbfs: float   # RMS of the speech returned
    studio: bool        # a training recording: gain kept below clipping (peak <= -1 dBFS)


def utter(u: Utterance) -> tuple[np.ndarray, np.ndarray]:
    """One utterance at 16 kHz, trimmed, at its level; a pure function of ``u``.

    eSpeak's 22,050 Hz output is resampled with a polyphase anti-aliasing filter (320/441)
    and trimmed to the samples louder than 40 dB under its peak; the word spans follow.

    Returns:
      ``(speech [T] float, spans [W, 2])``: each word's ``[start, end)`` in ``speech``.
    """
    raw, spans = speak_words(u.text, u.voice, pitch=u.pitch, pitch_range=u.pitch_range,
                             rate=u.rate, seed=u.seed)
    x = resample_poly(raw / _FULL_SCALE, SAMPLE_RATE // 50, _ESPEAK_RATE // 50)
    first, last = _loud_span(x)
    speech = x[first:last]
    spans = np.clip(np.round(spans * SAMPLE_RATE / _ESPEAK_RATE).astype(np.int64) - first,
                    0, len(speech))
    speech = speech * 10 ** ((u.level_dbfs - _rms_db(speech)) / 20)
    if u.studio and len(speech):
        speech = speech * min(1.0, _STUDIO_PEAK / np.abs(speech).max())
    return speech, spans


def _rms_db(x: np.ndarray) -> float:
    return 10 * np.log10(np.mean(np.square(x)) + 1e-20)


def _loud_span(x: np.ndarray, below_peak_db: float = 40.0) -> tuple[int, int]:
    """``[first, last)`` of the samples louder than ``below_peak_db`` under the peak."""
    loud = np.flatnonzero(np.abs(x) > np.abs(x).max() * 10 ** (-below_peak_db / 20)) \
        if len(x) else np.zeros(0, np.int64)
    return (int(loud[0]), int(loud[-1]) + 1) if loud.size else (0, len(x))


def _unload(lib: ctypes.CDLL) -> None:
    """Unloads the library so that the next utterance starts from fresh static state."""
    handle = lib._handle
    del lib
    # dlclose on POSIX, FreeLibrary on Windows: _ctypes has the one of its platform
    close = getattr(_ctypes, "dlclose" if hasattr(_ctypes, "dlclose") else "FreeLibrary")
    close(handle)
    if os.name == "posix":
        try:
            still = ctypes.CDLL(espeakng_loader.get_library_path(),
                                mode=os.RTLD_NOLOAD | ctypes.RTLD_LOCAL)
        except OSError:
            return
        _ctypes.dlclose(still._handle)
        raise RuntimeError(
            "libespeak-ng stays loaded after dlclose (another module holds it open), so "
            "utterances would depend on what was spoken before; speak() needs sole use "
            "of the library")


def _serve() -> None:
    """A synthesis worker: reads pickled lists of ``Utterance`` tuples from standard input
    and writes ``(True, [utter(u), ...])`` (or ``(False, exception)``) to standard output,
    until its input closes."""
    import pickle
    import signal
    import sys
    import traceback

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's; it closes us
    results = os.fdopen(os.dup(1), "wb")
    os.dup2(2, 1)  # what the library prints goes to standard error, not into the results
    jobs = sys.stdin.buffer
    while True:
        try:
            job = pickle.load(jobs)
        except EOFError:
            return
        try:
            reply = pickle.dumps((True, [utter(Utterance(*u)) for u in job]),
                                 pickle.HIGHEST_PROTOCOL)
        except Exception as error:  # noqa: BLE001 -- handed to the caller
            error.add_note(f"in a world synthesis worker:\n{traceback.format_exc()}")
            try:
                reply = pickle.dumps((False, error), pickle.HIGHEST_PROTOCOL)
            except Exception:  # noqa: BLE001 -- an exception that does not pickle
                reply = pickle.dumps((False, RuntimeError(traceback.format_exc())))
        try:
            results.write(reply)
            results.flush()
        except BrokenPipeError:
            return


if __name__ == "__main__":
    _serve()
