"""A fixed sample of the mutation run (tests/tools/mutation.py, docs/mutation.md) in every CI run: three
mutants of different classes, each against the test that kills it in the full run, so that the
sample is reliable (a killing test that stops killing fails here) and takes seconds, not minutes."""

from __future__ import annotations

import pytest
from mutation import MUTANTS, run

SAMPLE = {
    "Monte Carlo samples half the range it says": "tests/runtime/test_meaning.py::test_monte_carlo_sampling_distribution",
    "--plant drops the scenario's controller": "tests/runtime/test_runtime.py::test_cli_plant_override_keeps_the_scenarios_controller",
    "figure-eight: wrong acceleration": "tests/runtime/test_meaning.py",
}


@pytest.mark.slow
@pytest.mark.xdist_group("mutation")  # a mutant is applied in the tree: no other test of this file beside it
@pytest.mark.parametrize("what", list(SAMPLE))
def test_sampled_mutant_is_killed(what):
    mutant = next(m for m in MUTANTS if m.what == what)
    killed, _, first = run(mutant, timeout=600, tests=[SAMPLE[what]])
    assert killed, f"the mutant '{what}' survives {SAMPLE[what]}"


@pytest.mark.xdist_group("mutation")
def test_every_mutant_applies_to_exactly_one_place():
    from mutation import ROOT

    for m in MUTANTS:
        assert (ROOT / m.file).read_text().count(m.old) == 1, (m.file, m.what)
