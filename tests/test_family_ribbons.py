"""Environment families and the ribbon (parameter-stripe) split."""

import subprocess
import sys

import numpy as np
import pytest

from iida_lite.data.ribbons import SPLITS, make_ribbon_split, split_counts
from iida_lite.envs.family import Parameter, ParameterSpace

SPACE = ParameterSpace((
    Parameter("mass", 0.15, 0.4, "kg"),
    Parameter("friction", 0.02, 0.1, "-"),
    Parameter("wind", -5.0, 5.0, "m/s"),
))


def test_split_counts_match_the_paper():
    assert split_counts(30, 0.8) == (24, 3, 3)


def test_splits_are_disjoint_and_cover_every_ribbon():
    split = make_ribbon_split(SPACE, seed=3)
    for j in range(SPACE.dim):
        sets = [set(r[j].tolist()) for r in (split.ribbons(s) for s in SPLITS)]
        assert sets[0].isdisjoint(sets[1]) and sets[0].isdisjoint(sets[2])
        assert sets[1].isdisjoint(sets[2])
        assert set.union(*sets) == set(range(30))
        assert [len(s) for s in sets] == [24, 3, 3]


def test_shuffle_depends_on_the_seed_and_is_not_contiguous():
    a = make_ribbon_split(SPACE, seed=0).assignment
    b = make_ribbon_split(SPACE, seed=1).assignment
    assert not np.array_equal(a, b)
    contiguous = make_ribbon_split(SPACE, contiguous=True).assignment
    assert np.all(contiguous[:, -3:] == 2) and not np.array_equal(a, contiguous)


@pytest.mark.parametrize("name", SPLITS)
def test_every_coordinate_of_a_sample_lies_in_its_split(name):
    split = make_ribbon_split(SPACE, seed=7)
    x = split.sample(name, 2000, rng=0)
    assert x.shape == (2000, SPACE.dim)
    SPACE.validate(x)
    assert np.all(split.split_of(x) == SPLITS.index(name))


def test_split_is_reproducible_across_processes():
    code = ("from iida_lite.envs.family import Parameter, ParameterSpace;"
            "from iida_lite.data.ribbons import make_ribbon_split;"
            "s = ParameterSpace((Parameter('a', 0, 1, '-'), Parameter('b', -1, 1, '-')));"
            "print(make_ribbon_split(s, seed=11).assignment.tolist());"
            "print(make_ribbon_split(s, seed=11).sample('test', 3, 5).tolist())")
    outs = {subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                           check=True).stdout for _ in range(2)}
    assert len(outs) == 1
    local = make_ribbon_split(ParameterSpace((Parameter("a", 0, 1, "-"),
                                              Parameter("b", -1, 1, "-"))), seed=11)
    assert str(local.assignment.tolist()) in outs.pop()


def test_validate_names_the_offending_parameter():
    with pytest.raises(ValueError, match="friction"):
        SPACE.validate([0.2, 0.5, 0.0])
    with pytest.raises(ValueError, match="NaN"):
        SPACE.validate([0.2, np.nan, 0.0])
    with pytest.raises(ValueError, match="shape"):
        SPACE.validate([0.2, 0.05])
    with pytest.raises(KeyError, match="allowed"):
        SPACE.from_dict({"mas": 0.2})


def test_unit_scaling_round_trips():
    x = SPACE.sample_uniform(10, np.random.default_rng(0))
    np.testing.assert_allclose(SPACE.from_unit(SPACE.to_unit(x)), x)
    assert np.all((SPACE.to_unit(x) >= 0) & (SPACE.to_unit(x) <= 1))


def test_bad_split_name_and_seed():
    split = make_ribbon_split(SPACE, seed=0)
    with pytest.raises(ValueError, match="allowed"):
        split.sample("validation", 3, 0)
    with pytest.raises(ValueError, match="seed"):
        make_ribbon_split(SPACE, seed=-1)
