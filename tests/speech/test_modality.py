"""``speech.MODALITY``: the pipeline's view of the speech classifier."""

import inspect
import json

import jax
import numpy as np

from jaxintent import speech
from jaxintent.modality import UNAVAILABLE, check_predictions


def test_modality_fields():
    m = speech.MODALITY
    assert (m.name, m.train_field, m.episode_field) == ("speech", "keywords", "speech")
    assert m.default_config().to_dict() == speech.default_config().to_dict()
    assert inspect.signature(m.fit).parameters["progress"].default is False


def test_save_load_round_trip_predicts_the_same(tiny_model, mixed_episodes, tiny_scenario,
                                                tiny_config, tmp_path):
    m = speech.MODALITY
    loaded = m.load(m.save(tiny_model, tmp_path / "speech.msgpack"))
    assert loaded.record == tiny_model.record
    jax.tree.map(np.testing.assert_array_equal, loaded.variables, tiny_model.variables)
    log_p, available = m.predict_episodes(tiny_model, mixed_episodes, tiny_scenario,
                                          tiny_config)
    again, available_again = m.predict_episodes(loaded, mixed_episodes, tiny_scenario,
                                                tiny_config)
    np.testing.assert_array_equal(again, log_p)
    np.testing.assert_array_equal(available_again, available)
    assert json.loads(json.dumps(m.summary(loaded))) == m.summary(tiny_model)


def test_empty_sentence_is_unavailable_with_a_zero_row(tiny_model, mixed_episodes,
                                                       tiny_scenario, tiny_config):
    m = speech.MODALITY
    log_p, available = m.predict_episodes(tiny_model, mixed_episodes, tiny_scenario,
                                          tiny_config)
    np.testing.assert_array_equal(available, [True, False, True])
    assert np.asarray(available).dtype == bool
    np.testing.assert_array_equal(log_p[1], np.full(3, UNAVAILABLE, np.float32))
    # The pipeline's boundary check accepts the output unchanged.
    checked, ok = check_predictions(m, log_p, available, 3, tiny_scenario.num_intentions)
    np.testing.assert_array_equal(checked, np.asarray(log_p))
    np.testing.assert_array_equal(ok, available)
