"""The usage examples in the docstrings run and print what they say."""

import doctest

import pytest

from jaxintent.gesture import _gaussian, promp
from jaxintent.arm import kinematics


@pytest.mark.parametrize("module", [_gaussian, promp, kinematics], ids=lambda m: m.__name__)
def test_docstring_examples(module):
    result = doctest.testmod(module)
    assert result.attempted > 0 and result.failed == 0
