"""jaxintent.timing: stages add up, and each stage's end is a DEBUG record."""

import logging

import pytest

from jaxintent.timing import Timings


def test_a_stage_timed_twice_adds_up_and_each_end_is_a_debug_record(caplog):
    timings = Timings()
    with caplog.at_level(logging.DEBUG, logger="jaxintent.timing"):
        with timings.timed("train"):
            pass
        with timings.timed("pool"):
            pass
        with pytest.raises(RuntimeError), timings.timed("train"):
            raise RuntimeError("a failed stage still counts")
    assert [(r.stage, r.levelno) for r in caplog.records] == [
        ("train", logging.DEBUG), ("pool", logging.DEBUG), ("train", logging.DEBUG)]
    train = sum(r.seconds for r in caplog.records if r.stage == "train")
    assert timings.seconds["train"] == pytest.approx(train)
    rounded = timings.rounded(total=True)
    assert list(rounded) == ["train", "pool", "total"]
    assert rounded["total"] >= rounded["train"] + rounded["pool"] - 2e-3


def test_announced_stages_say_when_they_start_and_how_long_they_took(caplog):
    timings = Timings(announce=True)
    with caplog.at_level(logging.INFO, logger="jaxintent"), timings.timed("fusion_methods"):
        pass
    assert [r.levelno for r in caplog.records] == [logging.INFO, logging.INFO]
    assert caplog.records[0].getMessage() == "fusion methods …"
    assert caplog.records[1].getMessage().startswith("fusion methods: 0.0 s")
    assert not hasattr(caplog.records[0], "stage") and caplog.records[1].stage == (
        "fusion_methods")
