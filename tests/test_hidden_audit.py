"""Audit of the hidden tests (``teaching/hidden_tests``) against known wrong answers.

* Every hidden test passes the reference answer (``iida_lite.course.solutions``) for each of
  several per-term seeds ``HIDDEN_SEED``, and leaves the caller's global RNGs alone.
* Every known wrong answer of ``teaching/wrong_answers.py`` fails it, for each seed, with the
  test's own verdict (an ``ExerciseError``, an ``AssertionError``), not a ``NameError`` about
  ``HIDDEN_SEED`` or a crash.
* Every exercise has at least two known wrong answers.
* No hidden test holds a literal seed: its inputs follow ``HIDDEN_SEED`` (same seed, same
  inputs; another seed, other inputs and other generators handed to the answer).
"""

from __future__ import annotations

import re
import runpy

import numpy as np
import pytest
import torch
from torch import nn

from iida_lite.course import assignments
from iida_lite.course.exercise_kit import load_solutions

solutions = load_solutions()
SEEDS = (0, 1, 12345, 2**31 - 1, 987654321)
NAMES = sorted(assignments.EXERCISES)
WRONG_ANSWERS = runpy.run_path(str(assignments.TEACHING_DIR / "wrong_answers.py"))[
    "WRONG_ANSWERS"]
WRONG = [(name, label) for name in NAMES for label in sorted(WRONG_ANSWERS.get(name, {}))]
#: a literal seed: manual_seed(18_003), default_rng(5), default_rng([3, n]), seed=4, 18_000...
LITERAL_SEED = re.compile(r"(manual_seed|default_rng|SeedSequence)\(\s*\[?\s*\d"
                          r"|\bseed\s*=\s*\d|\b18_?\d{3}\b")


def _path(name: str):
    return assignments.HIDDEN_TESTS_DIR / f"{name.replace('-', '_')}.py"


def _hidden_test(name: str, seed: int):
    """The hidden test of ``name`` as the export inlines it, below ``HIDDEN_SEED = seed``."""
    return runpy.run_path(str(_path(name)), init_globals={"HIDDEN_SEED": seed})["hidden_test"]


def _reference(name: str):
    return getattr(solutions, name.replace("-", "_"))


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("name", NAMES)
def test_the_reference_passes_the_hidden_test(name, seed):
    legacy_state = np.random.get_state  # noqa: NPY002 - the notebook's global numpy RNG
    torch_state, np_state = torch.get_rng_state(), repr(legacy_state())
    verdict = _hidden_test(name, seed)(_reference(name))
    assert isinstance(verdict, str) and verdict
    assert torch.equal(torch.get_rng_state(), torch_state), "the global torch RNG was reseeded"
    assert repr(legacy_state()) == np_state, "the global numpy RNG was used"


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize(("name", "label"), WRONG, ids=[f"{n}:{lab}" for n, lab in WRONG])
def test_a_known_wrong_answer_fails_the_hidden_test(name, label, seed):
    test = _hidden_test(name, seed)
    try:
        verdict = test(WRONG_ANSWERS[name][label])
    except Exception as err:  # any failure, inspected below
        assert isinstance(err, AssertionError), (
            f"{name} / {label}, HIDDEN_SEED={seed}: failed by a crash, not the test's verdict: "
            f"{type(err).__name__}: {err}")
        assert "HIDDEN_SEED" not in str(err)
    else:
        pytest.fail(f"the known wrong answer {label!r} of {name} passes its hidden test with "
                    f"HIDDEN_SEED={seed} ({verdict!r}): strengthen teaching/hidden_tests/"
                    f"{_path(name).name}")


def test_every_exercise_has_at_least_two_wrong_answers():
    assert set(WRONG_ANSWERS) == set(assignments.EXERCISES)
    few = {name: sorted(answers) for name, answers in WRONG_ANSWERS.items() if len(answers) < 2}
    assert not few, f"exercises with fewer than two known wrong answers: {few}"


@pytest.mark.parametrize("name", NAMES)
def test_no_literal_seed_in_a_hidden_test(name):
    text = _path(name).read_text()
    literal = [m.group(0) for m in LITERAL_SEED.finditer(text)]
    assert not literal, f"{_path(name).name} holds literal seeds {literal}: derive them from " \
                        "HIDDEN_SEED"
    assert "HIDDEN_SEED" in text
    assert not re.search(r"^\s*HIDDEN_SEED\s*=", text, re.MULTILINE), "the export defines it"


def _fingerprint(x) -> tuple:
    """What identifies an input handed to the answer (a generator by its state)."""
    if isinstance(x, np.random.Generator):
        return ("generator", repr(x.bit_generator.state))
    if isinstance(x, torch.Tensor):
        return ("tensor", tuple(x.shape), x.detach().cpu().numpy().tobytes())
    if isinstance(x, np.ndarray):
        return ("array", x.shape, x.tobytes())
    if isinstance(x, nn.Module):
        return ("module", *(_fingerprint(v) for v in x.state_dict().values()))
    if isinstance(x, dict):
        return ("dict", *((k, _fingerprint(v)) for k, v in sorted(x.items())))
    if isinstance(x, int | float | np.integer | np.floating):
        return ("number", float(x))
    return ("object", type(x).__name__)


def _inputs(name: str, seed: int) -> list[tuple]:
    """Fingerprints of every input the hidden test hands the reference answer."""
    ref, calls = _reference(name), []
    if isinstance(ref, type):
        class Spy(ref):
            def __init__(self, *args, **kwargs):
                calls.append(tuple(map(_fingerprint, args)))
                super().__init__(*args, **kwargs)

            def forward(self, *args):
                calls.append(tuple(map(_fingerprint, args)))
                return super().forward(*args)

        answer = Spy
    else:
        def answer(*args):
            calls.append(tuple(map(_fingerprint, args)))
            return ref(*args)
    _hidden_test(name, seed)(answer)
    return calls


@pytest.mark.parametrize("name", NAMES)
def test_the_inputs_follow_hidden_seed(name):
    first, again, other = _inputs(name, SEEDS[2]), _inputs(name, SEEDS[2]), _inputs(name, SEEDS[3])
    assert first == again, "not deterministic given HIDDEN_SEED"
    assert first != other, "another HIDDEN_SEED gave the same inputs"

    def generators(calls):
        return {fp for call in calls for fp in call if fp[0] == "generator"}

    shared = generators(first) & generators(other)
    assert not shared, "a generator handed to the answer does not depend on HIDDEN_SEED"
