"""16-bit PCM WAV files: strict reading (the speech front end's input form) and writing."""

from __future__ import annotations

import wave
from pathlib import Path

import numpy as np

from jaxintent.data.types import SAMPLE_RATE


def read_wav(path: str | Path, *, sample_rate: int = SAMPLE_RATE) -> np.ndarray:
    """Reads a mono 16-bit PCM WAV file.

    Args:
      path: the file.
      sample_rate: the rate the file must have (Hz).

    Returns:
      [T] int16 samples.

    Raises:
      ValueError: naming the file, for a missing, empty, truncated or non-PCM file, a wrong
        sample rate, more than one channel or a sample width other than 16 bits.
    """
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"{path}: no such WAV file")
    try:
        with wave.open(str(path), "rb") as w:
            channels, width, rate, frames = (w.getnchannels(), w.getsampwidth(),
                                             w.getframerate(), w.getnframes())
            data = w.readframes(frames)
    except (wave.Error, EOFError) as e:
        # EOFError carries no message: the file ends inside its RIFF header.
        reason = str(e) or ("the file is empty" if path.stat().st_size == 0 else
                            f"the file ends inside its header, after {path.stat().st_size} "
                            "bytes")
        raise ValueError(f"{path}: not a readable PCM WAV file ({reason})") from None
    if channels != 1:
        raise ValueError(f"{path}: expected mono audio, got {channels} channels "
                         "(mix down to one channel first)")
    if width != 2:
        raise ValueError(f"{path}: expected 16-bit PCM samples, got {8 * width}-bit")
    if rate != sample_rate:
        raise ValueError(f"{path}: expected a sample rate of {sample_rate} Hz, got {rate} Hz "
                         "(resample first)")
    if frames == 0:
        raise ValueError(f"{path}: the WAV file holds no samples")
    if len(data) != frames * width:
        raise ValueError(f"{path}: truncated WAV file: the header announces {frames} samples, "
                         f"the file holds {len(data) // width}")
    return np.frombuffer(data, dtype="<i2").astype(np.int16)


def write_wav(path: str | Path, samples: np.ndarray, *, sample_rate: int = SAMPLE_RATE):
    """Writes [T] int16 samples as a mono 16-bit PCM WAV file (byte-for-byte deterministic)."""
    samples = np.asarray(samples)
    if samples.dtype != np.int16 or samples.ndim != 1:
        raise ValueError(f"{path}: expected [T] int16 samples, got {samples.dtype} "
                         f"{samples.shape}")
    with wave.open(str(path), "wb") as w:
        w.setnchannels(1)
        w.setsampwidth(2)
        w.setframerate(sample_rate)
        w.writeframes(samples.astype("<i2").tobytes())
