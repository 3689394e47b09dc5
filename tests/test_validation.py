"""validate_distribution and friends: each bad input gives its documented error."""

import numpy as np
import pytest

import jaxintent as ji


def test_valid_inputs_pass_and_are_returned():
    p = np.array([[0.2, 0.8], [0.5, 0.5]])
    assert ji.validate_distribution(p, num_classes=2).dtype == np.float64
    ji.validate_distribution(np.log(p), log=True)
    with np.errstate(divide="ignore"):
        ji.validate_distribution(np.log([1.0, 0.0]), log=True)  # -inf is a valid log(0)
    ji.validate_distribution([0.333, 0.333, 0.333])  # three decimals, within tolerance


@pytest.mark.parametrize("x, kwargs, match", [
    ([[0.5, np.nan]], {}, "NaN"),
    ([[-0.1, 1.1]], {}, "≥ 0"),
    ([[0.0, 1.5]], {}, "≤ 1"),
    ([[0.2, 0.3]], {}, "row 0 sums to 0.5"),
    ([0.2, 0.3], {}, "it sums to 0.5"),
    (0.5, {}, "shape"),
    ([[0.5, 0.5]], {"num_classes": 9}, "K = 9"),
    ([[0.1, -0.1]], {"log": True}, "≤ 0"),
    ([[np.inf, 0.0]], {"log": True}, r"\+inf"),
    ([[np.log(0.2), np.log(0.3)]], {"log": True}, "sums to 0.5"),
    ("abc", {}, "expected numbers"),
])
def test_bad_distributions(x, kwargs, match):
    with pytest.raises(ValueError, match=match):
        ji.validate_distribution(x, name="speech.csv", **kwargs)


# Each message quotes the first offending value (C order) at its own index: the value and
# the index must name the same entry, the first one at fault, not the largest.
@pytest.mark.parametrize("x, kwargs, message", [
    ([[0.2, 0.5, 0.3]], {"log": True}, "log-probabilities must be ≤ 0; 0.2 at (0, 0)"),
    ([-0.5, 0.6, -0.1], {"log": True}, "log-probabilities must be ≤ 0; 0.6 at 1"),
    ([[0.5, 0.5], [0.3, -0.1], [-0.9, 1.9]], {}, "probabilities must be ≥ 0; -0.1 at (1, 1)"),
    ([[0.0, 1.0], [0.0, 1.2], [0.0, 1.9]], {}, "probabilities must be ≤ 1; 1.2 at (1, 1)"),
    ([[[0.5, 0.5], [0.5, np.nan]]], {}, "contains NaN at (0, 1, 1)"),
    ([[0.5, 0.5], [0.5, np.inf]], {}, "probabilities contain inf at (1, 1)"),
    ([[-1.0, np.inf]], {"log": True}, "log-probabilities contain +inf at (0, 1)"),
    ([[0.5, 0.5], [0.2, 0.3], [0.1, 0.1]], {},
     "probabilities must sum to 1 (±0.001); row 1 sums to 0.5"),
    ([[[0.5, 0.5], [0.5, 0.5]], [[0.5, 0.5], [0.6, 0.6]]], {},
     "probabilities must sum to 1 (±0.001); row (1, 1) sums to 1.2"),
])
def test_the_message_gives_the_first_bad_value_at_its_own_index(x, kwargs, message):
    with pytest.raises(ValueError) as e:
        ji.validate_distribution(x, **kwargs)
    assert str(e.value) == f"distribution: {message}"


def test_the_doctest_example_of_the_issue():
    with pytest.raises(ValueError, match=r"^distribution: log-probabilities must be ≤ 0; 0\.2 "
                       r"at \(0, 0\)$"):
        ji.validate_distribution([[0.2, 0.5, 0.3]], log=True)


def test_error_names_the_input():
    with pytest.raises(ValueError, match="^speech.csv: "):
        ji.validate_distribution([0.2, 0.3], name="speech.csv")


def test_labels_and_weights():
    assert ji.validate_labels([0, 8], 9).dtype == np.int32
    with pytest.raises(ValueError, match=r"^labels: intention indices must lie in \[0, 9\); 9 "
                       r"at 1$"):
        ji.validate_labels([0, 9, -1], 9)
    with pytest.raises(ValueError, match="integer"):
        ji.validate_labels([0.5], 9)
    with pytest.raises(ValueError, match=r"\[N\]"):
        ji.validate_labels([[0, 1]], 9)
    ji.validate_weights([1.0, 0.0, 2.0, 1.0], 4)
    with pytest.raises(ValueError, match="^weights: weights must be finite and ≥ 0; -1 at 1$"):
        ji.validate_weights([1.0, -1.0, 1.0, np.nan], 4)
    with pytest.raises(ValueError, match=r"nan at \(1, 0\)$"):
        ji.validate_weights([[1.0, 1.0], [np.nan, 1.0]], 2)
    with pytest.raises(ValueError, match=r"\[\.\.\., 4\]"):
        ji.validate_weights([1.0, 1.0], 4)
