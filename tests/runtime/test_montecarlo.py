"""Monte-Carlo study: batched runs equal single runs, seeded reproducibility, outputs."""

from __future__ import annotations

import csv
import subprocess
import sys

import numpy as np
import pytest

import a4wd1_codegen as a4
from a4wd1_codegen.params import PARAM_NAMES
from a4wd1_codegen.studies.montecarlo import UNCERTAIN, monte_carlo


@pytest.fixture(scope="module")
def study():
    return monte_carlo("test4", runs=24, duration=4.0, workers=2, seed=11)


def test_batched_runs_equal_single_runs(study):
    for i in (0, 5, 23):
        single = a4.simulate(study.scenario_of(i), duration=4.0)
        en = single.error_norm
        assert study.final_error[i] == en[-1]
        assert study.max_error[i] == en.max()
        assert study.max_torque[i] == np.abs(single.tau[:-1]).max()
        assert np.array_equal(study.error[i], en[::10])


def test_runs_differ_and_sample_only_the_inertial_parameters(study):
    nominal = a4.Params.paper().as_vector()
    for j, name in enumerate(PARAM_NAMES):
        col = study.params[:, j]
        if name in UNCERTAIN:
            assert np.unique(col).size == study.runs
            assert np.all(np.abs(col / nominal[j] - 1) <= 0.2 + 1e-12)
        else:
            assert np.all(col == nominal[j])
    assert np.unique(study.final_error).size == study.runs


def test_seeded_study_is_reproducible_with_any_worker_count(study):
    again = monte_carlo("test4", runs=24, duration=4.0, workers=1, seed=11)
    assert np.array_equal(again.final_error, study.final_error)
    assert np.array_equal(again.params, study.params)
    other = monte_carlo("test4", runs=24, duration=4.0, workers=2, seed=12)
    assert not np.array_equal(other.final_error, study.final_error)


def test_csv_and_plot(study, tmp_path):
    study.to_csv(str(tmp_path / "mc.csv"))
    with (tmp_path / "mc.csv").open() as fh:
        rows = list(csv.reader(fh))
    assert rows[0][:2] == ["run", "eta_seed"] and rows[0][-4:] == ["max_e", "max_e_after_3s", "final_e", "max_tau"]
    assert len(rows) == study.runs + 1
    assert float(rows[3][-2]) == pytest.approx(study.final_error[2], rel=1e-9)
    study.plot(str(tmp_path / "mc.png"))
    assert (tmp_path / "mc.png").read_bytes()[:4] == b"\x89PNG"


def test_cli_montecarlo(tmp_path):
    res = subprocess.run([sys.executable, "-m", "a4wd1_codegen", "montecarlo", "--scenario", "test2", "--runs", "6",
                          "--duration", "2", "--csv", str(tmp_path / "m.csv"), "--quiet"], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    assert "6 runs of 2 s" in res.stdout
    bad = subprocess.run([sys.executable, "-m", "a4wd1_codegen", "montecarlo", "--runs", "0"], capture_output=True, text=True)
    assert bad.returncode == 2 and "runs = 0" in bad.stderr


@pytest.mark.slow
def test_parallel_study_equals_the_serial_one():
    """The parallel engine gives the serial rows exactly (its speed is measured by `make bench`)."""
    par = monte_carlo("test4", runs=40, workers=2)
    ser = monte_carlo("test4", runs=40, workers=1)
    assert np.array_equal(par.final_error, ser.final_error)
    assert np.array_equal(par.max_error_after, ser.max_error_after, equal_nan=True)


def test_study_on_the_rigid_plant_with_the_paper_controller():
    mc = monte_carlo("test2-rigid", runs=4, duration=2.0, workers=2, seed=3, eta=1.0)
    assert mc.params.shape == (4, 11)
    single = a4.simulate(mc.scenario_of(2), duration=2.0)
    assert single.scenario.plant_model == "rigid_body" and single.scenario.controller_model == "paper"
    assert mc.final_error[2] == single.error_norm[-1]
