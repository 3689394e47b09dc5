"""The classifier-outputs format: round trip, and one clear error per kind of bad input."""

import io
import zipfile

import numpy as np
import pytest

from jaxintent.data.outputs import FORMAT, ClassifierOutputs, load_outputs, save_outputs

MODALITIES = ("speech", "gesture", "gaze")
INTENTIONS = ("board", "tomato", "potato", "roll")


def outputs(n=6, seed=0):
    rng = np.random.default_rng(seed)
    lp = np.log(rng.dirichlet(np.ones(len(INTENTIONS)), size=(n, len(MODALITIES))))
    mask = rng.random((n, len(MODALITIES))) < 0.7
    lp[~mask] = np.nan  # an unavailable modality's row may hold anything
    return ClassifierOutputs(lp.astype(np.float32), mask, rng.integers(0, 4, n), MODALITIES,
                             INTENTIONS)


def fields(o):
    """The arrays of a valid file, for tests to break one at a time."""
    return {"format": np.asarray(FORMAT), "format_version": np.int64(1),
            "log_probs": o.log_probs, "mask": o.mask,
            "labels": np.asarray(INTENTIONS)[o.labels], "modalities": np.asarray(MODALITIES),
            "intentions": np.asarray(INTENTIONS)}


def write(path, arrays):
    with path.open("wb") as f:
        np.savez(f, **arrays)
    return path


def test_round_trip_keeps_everything_and_stores_labels_by_name(tmp_path):
    o = outputs()
    assert np.all(o.log_probs[~o.mask] == 0) and np.isfinite(o.log_probs).all()
    path = save_outputs(o, tmp_path / "sub" / "calibration.npz")
    back = load_outputs(path)
    np.testing.assert_array_equal(back.log_probs, o.log_probs)
    assert back.log_probs.dtype == np.float32
    np.testing.assert_array_equal(back.mask, o.mask)
    np.testing.assert_array_equal(back.labels, o.labels)
    assert (back.modalities, back.intentions) == (MODALITIES, INTENTIONS)
    with np.load(path) as raw:
        assert raw["labels"].tolist() == [INTENTIONS[i] for i in o.labels]
    # Reproducible bytes: the same outputs make the same file.
    assert save_outputs(o, tmp_path / "again.npz").read_bytes() == path.read_bytes()


def test_labels_by_name_survive_a_reordering_of_intentions(tmp_path):
    o = outputs()
    order = [2, 0, 3, 1]
    arrays = fields(o) | {"log_probs": o.log_probs[..., order],
                          "intentions": np.asarray(INTENTIONS)[order]}
    back = load_outputs(write(tmp_path / "o.npz", arrays))
    assert [back.intentions[i] for i in back.labels] == [INTENTIONS[i] for i in o.labels]


@pytest.mark.parametrize("change, match", [
    (lambda f: f.pop("mask"), r"missing key\(s\) \['mask'\]"),
    (lambda f: f.update(format=np.asarray("something-else")), "key 'format' must be"),
    (lambda f: f.update(format_version=np.int64(3)), "format_version.*newer"),
    (lambda f: f.update(mask=f["mask"].astype(np.int8)), "key 'mask' must be a bool"),
    (lambda f: f.update(log_probs=f["log_probs"][:, :2]), "key 'mask' must be.*\\[6, 2\\]"),
    (lambda f: f.update(log_probs=np.abs(f["log_probs"])), "key 'log_probs'.*≤ 0"),
    (lambda f: f.update(log_probs=f["log_probs"] - 1), "key 'log_probs'.*sum to 1"),
    (lambda f: f.update(labels=np.asarray(["board", "cake"] * 3)),
     "key 'labels': intention 'cake' at 1 is not in key 'intentions'"),
    (lambda f: f.update(labels=np.arange(6)), "key 'labels' must be a 1-D array of names"),
    (lambda f: f.update(modalities=np.asarray(["speech", "speech", "gaze"])),
     "key 'modalities' must hold 3 distinct names"),
    (lambda f: f.update(intentions=np.asarray(INTENTIONS[:3])),
     "key 'labels': intention 'roll' at|expected K = 3 intentions"),
])
def test_bad_files_name_the_file_and_key(tmp_path, change, match):
    arrays = fields(outputs())
    change(arrays)
    path = write(tmp_path / "bad.npz", arrays)
    with pytest.raises(ValueError, match=match) as e:
        load_outputs(path)
    assert str(e.value).startswith(f"{path}: ")


def test_a_bad_row_is_reported_at_its_index(tmp_path):
    o = outputs()
    n, m = map(int, np.argwhere(o.mask)[1])
    lp = o.log_probs.copy()
    lp[n, m] = np.log([0.5, 0.5, 0.5, 0.5])
    path = write(tmp_path / "bad.npz", fields(o) | {"log_probs": lp})
    with pytest.raises(ValueError, match=rf"row \({n}, {m}\) sums to 2"):
        load_outputs(path)


def test_unreadable_files(tmp_path):
    with pytest.raises(ValueError, match="no such file"):
        load_outputs(tmp_path / "nope.npz")
    with pytest.raises(ValueError, match="is a directory"):
        load_outputs(tmp_path)
    text = tmp_path / "text.npz"
    text.write_text("not a zip")
    with pytest.raises(ValueError) as e:
        load_outputs(text)
    assert str(e.value) == (f"{text}: not a valid .npz archive (not a zip file; write it with "
                            "numpy.savez)")
    # Pickled object arrays are refused, never executed, and never advised to be unpickled.
    buf = io.BytesIO()
    np.lib.format.write_array(buf, np.asarray([{"a": 1}], dtype=object), allow_pickle=True)
    pickled = tmp_path / "pickled.npz"
    with zipfile.ZipFile(pickled, "w") as z:
        z.writestr("labels.npy", buf.getvalue())
    with pytest.raises(ValueError, match=f"^{pickled}: key 'labels': holds pickled Python "
                       "objects, which jaxintent never loads") as e:
        load_outputs(pickled)
    assert "allow_pickle" not in str(e.value)


def test_construction_checks_names_against_shapes():
    o = outputs()
    with pytest.raises(ValueError, match="ClassifierOutputs: field 'log_probs': expected K = "
                       "3 intentions"):
        ClassifierOutputs(o.log_probs, o.mask, o.labels, MODALITIES, INTENTIONS[:3])
    with pytest.raises(ValueError, match="ClassifierOutputs: field 'modalities' must hold 3"):
        ClassifierOutputs(o.log_probs, o.mask, o.labels, MODALITIES[:2], INTENTIONS)
    with pytest.raises(ValueError, match="ClassifierOutputs: field 'labels'.*\\[0, 4\\)"):
        ClassifierOutputs(o.log_probs, o.mask, o.labels + 4, MODALITIES, INTENTIONS)
    with pytest.raises(ValueError, match="ClassifierOutputs: field 'log_probs' must be a "
                       "float array"):
        ClassifierOutputs(o.log_probs[0], o.mask, o.labels, MODALITIES, INTENTIONS)


QUALITY_NAMES = (("snr_db", "keyword_margin"), ("log_likelihood",), ())


def with_quality(o, seed=1):
    rng = np.random.default_rng(seed)
    q = rng.normal(size=(o.num_examples, len(MODALITIES), 2)).astype(np.float32)
    return ClassifierOutputs(o.log_probs, o.mask, o.labels, MODALITIES, INTENTIONS, q,
                             QUALITY_NAMES)


def test_quality_signals_round_trip_with_padding_and_unavailable_rows_zeroed(tmp_path):
    o = with_quality(outputs())
    # Padding columns (gesture's second, gaze's both) and unavailable rows hold 0.
    assert np.all(o.quality[:, 1, 1] == 0) and np.all(o.quality[:, 2] == 0)
    assert np.all(o.quality[~o.mask] == 0)
    assert np.any(o.quality[o.mask[:, 0], 0] != 0)
    back = load_outputs(save_outputs(o, tmp_path / "q.npz"))
    np.testing.assert_array_equal(back.quality, o.quality)
    assert back.quality_names == QUALITY_NAMES
    # A version-1 file (no quality) still loads, without signals.
    old = load_outputs(write(tmp_path / "v1.npz", fields(o)))
    assert old.quality is None and old.quality_names == ()


@pytest.mark.parametrize("change, match", [
    (lambda a: a.pop("quality_names"), "'quality_names' is missing"),
    (lambda a: a.update(quality=a["quality"][:, :2]),
     r"'quality' must be .*\[\.\.\., M\] = \[6, 3\]"),
    (lambda a: a.update(quality_names=np.asarray([["a", "a"], ["", ""], ["", ""]])),
     r"'quality_names'\[0\] must hold at most 2 distinct"),
])
def test_bad_quality_fields_are_named(tmp_path, change, match):
    o = with_quality(outputs())
    arrays = fields(o) | {"format_version": np.int64(2), "quality": o.quality,
                          "quality_names": np.asarray([["snr_db", "keyword_margin"],
                                                       ["log_likelihood", ""], ["", ""]])}
    change(arrays)
    with pytest.raises(ValueError, match=match):
        load_outputs(write(tmp_path / "bad.npz", arrays))


def test_non_finite_quality_of_an_available_row_is_named():
    o = outputs()
    q = np.zeros((o.num_examples, len(MODALITIES), 2), np.float32)
    n = int(np.flatnonzero(o.mask[:, 0])[0])
    q[n, 0, 1] = np.nan
    with pytest.raises(ValueError, match=rf"quality\[{n}, 0, 1\] = nan"):
        ClassifierOutputs(o.log_probs, o.mask, o.labels, MODALITIES, INTENTIONS, q,
                          QUALITY_NAMES)


# --- leading axes: the stress test's episodes of several observations ------------------


def test_outputs_with_leading_axes_reshape_take_and_concatenate(tmp_path):
    from jaxintent.data.outputs import OutputNames, concatenate

    flat = outputs(n=12, seed=3)
    episodes = flat.reshape(4, 3)                       # 4 episodes of 3 observations
    assert episodes.shape == (4, 3) and episodes.num_examples == 12
    assert episodes.log_probs.shape == (4, 3, 3, 4) and episodes.mask.shape == (4, 3, 3)
    np.testing.assert_array_equal(episodes.reshape(-1).log_probs, flat.log_probs)
    picked = episodes.take(np.array([2, 0]))
    np.testing.assert_array_equal(picked.labels, flat.labels.reshape(4, 3)[[2, 0]])
    np.testing.assert_array_equal(episodes.take(slice(1, 3), axis=1).labels,
                                  flat.labels.reshape(4, 3)[:, 1:3])
    both = concatenate([flat, outputs(n=5, seed=4)])
    assert both.shape == (17,) and both.names == OutputNames(MODALITIES, INTENTIONS)
    np.testing.assert_array_equal(both.labels[:12], flat.labels)
    # On disk the examples are flat: an [N, A + 1] set is written as N · (A + 1) rows.
    back = load_outputs(save_outputs(episodes, tmp_path / "o.npz"))
    np.testing.assert_array_equal(back.log_probs, flat.log_probs)
    with pytest.raises(ValueError, match=r"field 'labels' must have shape \[\.\.\.\] = "
                       r"\[4, 3\]"):
        ClassifierOutputs(episodes.log_probs, episodes.mask, flat.labels, MODALITIES,
                          INTENTIONS)
    with pytest.raises(ValueError, match="concatenate: the outputs differ"):
        concatenate([flat, episodes])
    with pytest.raises(ValueError, match="take: axis 2 is not a leading axis"):
        episodes.take([0], axis=2)


# --- the CSV form: one row per episode and modality -----------------------------------


def test_csv_round_trip_gives_the_same_float32_outputs(tmp_path):
    o = with_quality(outputs(n=8, seed=5))
    assert not o.mask.all()  # unavailable rows are written with empty cells
    path = save_outputs(o, tmp_path / "mine.csv")
    back = load_outputs(path)
    for field in ("log_probs", "mask", "labels", "quality"):
        np.testing.assert_array_equal(getattr(back, field), getattr(o, field))
    assert back.log_probs.dtype == np.float32
    assert back.names == o.names
    assert save_outputs(o, tmp_path / "again.csv").read_bytes() == path.read_bytes()
    # A spreadsheet's byte-order mark is read past.
    bom = tmp_path / "bom.csv"
    bom.write_bytes(b"\xef\xbb\xbf" + path.read_bytes())
    np.testing.assert_array_equal(load_outputs(bom).log_probs, o.log_probs)


def test_a_csv_written_by_hand(tmp_path):
    path = tmp_path / "mine.csv"
    # Columns in any order; e2 has no gaze row, and a row with empty cells for gesture.
    path.write_text("modality,episode,board,tomato,label,speech.snr_db\n"
                    "speech,e1,0.25,0.75,tomato,12\n"
                    "gaze,e1,0.5,0.5,tomato,\n"
                    "\n"
                    "gesture,e2,,,board,\n"
                    "speech,e2,1,0,board,-3.5\n")
    o = load_outputs(path)
    assert (o.modalities, o.intentions) == (("speech", "gaze", "gesture"), ("board", "tomato"))
    assert o.labels.tolist() == [1, 0]
    assert o.mask.tolist() == [[True, True, False], [True, False, False]]
    np.testing.assert_allclose(np.exp(o.log_probs[0, 0]), [0.25, 0.75], rtol=1e-6)
    assert o.log_probs[1, 0, 1] == -np.inf  # a probability of 0, floored when fused
    assert o.quality_names == (("snr_db",), (), ())
    assert o.quality[:, 0, 0].tolist() == [12.0, -3.5]


HEADER = "episode,modality,label,a,b,speech.snr_db\n"


@pytest.mark.parametrize("text, message", [
    ("", "empty file"),
    ("episode,modality,a,b\ne1,speech,0.5,0.5\n",
     "the header must name the columns 'episode', 'modality' and 'label', then one column "
     "per intention; missing ['label'] in 'episode,modality,a,b'"),
    ("episode,modality,label,a,A\n", "column 'A' appears twice in the header (columns 4 "
     "and 5)"),
    ("episode,modality,label,speech.x\n", "the header names no intention columns"),
    (HEADER, "holds no rows"),
    (HEADER + "e1,speech,a,0.5,0.5,\n", "line 2, column 'speech.snr_db': empty; every "
     "'speech' row with probabilities needs its quality signals"),
    (HEADER + "e1,speech,a,0.5,x,3\n", "expected a number; 'x' at line 2, column 'b'"),
    (HEADER + "e1,speech,a,0.5,0.5,3\ne1,gaze,a,0.6,0.3,\n",
     "probabilities must sum to 1 (±0.001); line 3 sums to 0.9"),
    (HEADER + "e1,speech,a,0.5,0.5,3\ne2,gaze,b,0.6,0.3989,\n",
     "probabilities must sum to 1 (±0.001); line 3 sums to 0.9989"),
    (HEADER + "e1,speech,a,-0.1,1.1,0\n", "probabilities must be ≥ 0; -0.1 at line 2, "
     "column 'a'"),
    (HEADER + "e1,gaze,cake,0.5,0.5,\n", "line 2, column 'label': 'cake' is not an intention "
     "of the header ['a', 'b']"),
    (HEADER + "e1,gaze,a,0.5,0.5,\n\ne1,speech,b,0.5,0.5,3\n", "line 4, column 'label': "
     "'b', but line 2 gives episode 'e1' the label 'a'"),
    (HEADER + "e1,gaze,a,0.5,0.5,\ne1,gaze,a,0.5,0.5,\n", "line 3: episode 'e1' has a "
     "'gaze' row already (line 2)"),
    (HEADER + "e1,speech,a,0.5,,\n", "line 2, column 'b': empty; leave every intention cell "
     "of a row empty where the modality was not available, or none"),
    (HEADER + "e1,gaze,a,0.5\n", "line 2 has 4 fields, the header has 6"),
    (HEADER + ",gaze,a,0.5,0.5,\n", "line 2, column 'episode': empty"),
    (HEADER + "e1,gaze,a,0.5,0.5,3\n", "line 2, column 'speech.snr_db': a signal of "
     "'speech' on a 'gaze' row"),
    ("episode,modality,label,a,b,voice.snr_db\ne1,gaze,a,0.5,0.5,\n", "column "
     "'voice.snr_db': no row has modality 'voice' (the rows' modalities: ['gaze'])"),
    (HEADER + "e1,speech,a,0.5,0.5,inf\n", "line 2, column 'speech.snr_db': quality signals "
     "must be finite, got 'inf'"),
])
def test_a_bad_csv_is_reported_at_its_line_and_column(tmp_path, text, message):
    path = tmp_path / "mine.csv"
    path.write_text(text)
    with pytest.raises(ValueError) as e:
        load_outputs(path)
    assert str(e.value) == f"{path}: {message}"
