"""jaxintent.data._csv, the one CSV reader of the importer, the tables and the outputs CSV:
lines counted as an editor counts them, a byte-order mark read past, rows checked."""

import pytest

from jaxintent.data import _csv


def test_a_record_is_named_by_the_line_it_ends_on(tmp_path):
    path = tmp_path / "t.csv"
    path.write_bytes(b'\xef\xbb\xbfmodality,a,b\n"two\nlines",0.5,0.5\n\nspeech,1,0\n')
    assert list(_csv.records(path)) == [(1, ["modality", "a", "b"]),
                                        (3, ["two\nlines", "0.5", "0.5"]), (4, []),
                                        (5, ["speech", "1", "0"])]
    header, rows = _csv.table(path)
    assert header == ["modality", "a", "b"] and [line for line, _ in rows] == [3, 5]


def test_a_row_of_the_wrong_width_and_an_empty_file(tmp_path):
    path = tmp_path / "t.csv"
    path.write_text("modality,a,b\n speech , 1 ,0\ngaze,1\n")
    header, rows = _csv.table(path)
    assert next(rows) == (2, ["speech", "1", "0"])
    with pytest.raises(ValueError, match=f"^{path}: line 3 has 2 fields, the header has 3$"):
        next(rows)
    path.write_text("")
    with pytest.raises(ValueError, match=f"^{path}: empty file$"):
        _csv.table(path)
    path.write_bytes(b"a,\xff\n")
    with pytest.raises(ValueError, match=f"^{path}: not UTF-8 text"):
        _csv.table(path)
