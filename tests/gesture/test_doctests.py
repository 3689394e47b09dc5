"""The usage examples in the docstrings run and print what they say."""

import doctest

import pytest

from jaxintent import gaussian
from jaxintent.arm import kinematics
from jaxintent.gesture import promp


@pytest.mark.parametrize("module", [gaussian, promp, kinematics], ids=lambda m: m.__name__)
def test_docstring_examples(module):
    result = doctest.testmod(module)
    assert result.attempted > 0 and result.failed == 0
