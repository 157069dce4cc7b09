"""The run at the hardware limit and the studies beyond one machine: the reference computed
inside the generated loop equals the table path, the matched loop is chosen only when it
applies, and a Monte Carlo gives the same rows on threads, processes and a real Dask cluster."""

from __future__ import annotations

import importlib
import math
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import a4wd1_codegen as a4
from a4wd1_codegen import InputError
from a4wd1_codegen.signals import (
    SIGNAL_SIZE,
    ConstantPerturbation,
    Ellipse,
    FigureEight,
    FunctionPerturbation,
    FunctionTrajectory,
    Line,
    NoPerturbation,
    RandomPerturbation,
    SinusoidalPerturbation,
)
from a4wd1_codegen.studies.montecarlo import batches, monte_carlo

S = importlib.import_module("a4wd1_codegen.simulate")
TRAJECTORIES = [Ellipse(a=1.2, b=0.5, period=17.0, centre=(0.3, -0.2), phase=0.7), FigureEight(a=0.9, b=0.7, period=25.0),
                Line(start=(0.1, -0.3), velocity=(0.15, -0.05))]
PERTURBATIONS = [NoPerturbation(), ConstantPerturbation(value=(0.4, -0.7)),
                 SinusoidalPerturbation(amplitude=(1.5, 0.8), frequency=(0.4, 0.9), phase=(0.3, -1.1))]


def _signal_table(coef: np.ndarray, t: np.ndarray) -> np.ndarray:
    """[y, dy, ddy] from the generated loops' coefficients, written out independently."""
    out = np.empty((t.size, 6))
    for i in range(2):
        c, v, A, w, phi = coef[5 * i:5 * i + 5]
        out[:, i] = c + v * t + A * np.cos(w * t + phi)
        out[:, 2 + i] = v - A * w * np.sin(w * t + phi)
        out[:, 4 + i] = -A * w * w * np.cos(w * t + phi)
    return out


@pytest.mark.parametrize("traj", TRAJECTORIES, ids=lambda s: s.name)
def test_every_trajectory_family_is_its_coefficients(traj):
    t = np.random.default_rng(4).uniform(0, 60, 500)
    coef = traj.signal()
    assert coef.shape == (SIGNAL_SIZE,) == (a4.load("casadi").rk4_chunk_matched.size1_in(2),)
    np.testing.assert_allclose(_signal_table(coef, t), traj.table(t), rtol=0, atol=1e-13)


@pytest.mark.parametrize("pert", PERTURBATIONS, ids=lambda s: s.name)
def test_every_perturbation_family_is_its_coefficients(pert):
    t = np.random.default_rng(5).uniform(0, 60, 500)
    np.testing.assert_allclose(_signal_table(pert.signal(), t)[:, :2], pert(t), rtol=0, atol=1e-13)


def test_functions_and_random_signals_have_no_coefficients():
    assert FunctionTrajectory(lambda t: Ellipse()(t)).signal() is None
    assert RandomPerturbation().signal() is None
    assert FunctionPerturbation(lambda t: np.zeros((t.size, 2)), bound=1.0).signal() is None


def _table_path(monkeypatch):
    monkeypatch.setattr(S, "signal_chunk", lambda *a, **k: None)


@pytest.mark.parametrize("backend", ["c", "casadi"])
@pytest.mark.parametrize("traj,pert", [(TRAJECTORIES[0], PERTURBATIONS[2]), (TRAJECTORIES[1], PERTURBATIONS[1]),
                                       (TRAJECTORIES[2], PERTURBATIONS[0])], ids=["ellipse", "figure8", "line"])
def test_the_signals_loop_equals_the_table_loop(monkeypatch, backend, traj, pert):
    """2.5 s (not a whole number of chunks: the end sample comes from the padding)."""
    scn = a4.get_scenario("test3").with_(trajectory=traj, perturbation=pert, name="sig")
    F = a4.load(backend)
    p = scn.plant_params().as_vector()
    assert S.signal_chunk(F, scn, p, p, "") == "rk4_chunk_matched"
    fast = a4.simulate(scn, duration=2.5, backend=backend)
    _table_path(monkeypatch)
    slow = a4.simulate(scn, duration=2.5, backend=backend)
    for name in ("x", "z", "y", "y_d", "e", "tau"):
        a, b = getattr(fast, name), getattr(slow, name)
        assert np.all(np.isfinite(a)), name
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-10 * max(1.0, np.abs(b).max()), err_msg=name)


def test_the_skid_steer_controller_runs_its_signals_loop_the_same(monkeypatch):
    scn = a4.get_scenario("figure8-skid-ctrl")
    F = a4.load("c", model="skid_steer")
    assert S.signal_chunk(F, scn, scn.plant_params().as_vector(), scn.controller_params().as_vector(), "") \
        == "rk4_chunk_signals"
    fast = a4.simulate(scn, duration=1.3)
    _table_path(monkeypatch)
    slow = a4.simulate(scn, duration=1.3)
    np.testing.assert_allclose(fast.x, slow.x, rtol=0, atol=1e-10)
    np.testing.assert_allclose(fast.tau, slow.tau, rtol=0, atol=1e-10)


def test_the_matched_loop_only_when_the_controller_knows_the_plant():
    F = a4.load("c")
    scn = a4.get_scenario("test2")
    p = scn.plant_params().as_vector()
    assert S.signal_chunk(F, scn, p, p, "") == "rk4_chunk_matched"
    assert S.signal_chunk(F, scn, p, p * 1.01, "") is None  # a controller with a model error: the table loop
    assert S.signal_chunk(F, scn, p, p, "_ctrl_rigid_body") is None
    assert S.signal_chunk(F, scn.with_(perturbation=RandomPerturbation()), p, p, "") is None
    # and the run with a model error equals its table path, because it is one
    P = scn.plant_params()
    r = a4.simulate(scn, duration=1.0, controller_params=P.replace(m_c=P.m_c * 1.2))
    assert np.all(np.isfinite(r.x))


def test_a_diverging_signals_run_fails_with_the_time():
    scn = a4.get_scenario("test3").with_(gains=a4.Gains(k_p=(1e5, 1e5), k_d=(1e5, 1e5), k_i=(1e5, 1e5), gamma=(1e3, 1e3)))
    with pytest.raises(a4.SimulationError, match="at t = "):
        a4.simulate(scn, duration=3.0)


def test_batches_cover_every_run_once():
    for runs, workers in ((1, 4), (7, 2), (1000, 2), (65, 1)):
        got = [i for b in batches(runs, workers) for i in b]
        assert got == list(range(runs))


@pytest.fixture(scope="module")
def threaded():
    return monte_carlo("test4", runs=12, duration=3.5, seed=7, workers=2, engine="threads")


def _same_rows(a, b):
    for name in ("params", "seeds", "max_error", "max_error_after", "final_error", "max_torque", "error"):
        assert np.array_equal(getattr(a, name), getattr(b, name), equal_nan=True), name
    assert np.isfinite(a.max_error_after).all()


def test_processes_give_the_threads_rows(threaded):
    procs = monte_carlo("test4", runs=12, duration=3.5, seed=7, workers=2, engine="processes")  # fork or forkserver
    assert procs.where == "2 processes" and threaded.where == "2 threads"
    _same_rows(procs, threaded)
    _same_rows(monte_carlo("test4", runs=12, duration=3.5, seed=7, workers=1), threaded)


def test_engine_arguments_are_checked():
    with pytest.raises(InputError, match="unknown engine 'gpu'"):
        monte_carlo("test4", runs=2, duration=0.5, engine="gpu")
    with pytest.raises(InputError, match="needs engine 'dask'"):
        monte_carlo("test4", runs=2, duration=0.5, engine="threads", dask="local")
    user = a4.get_scenario("test4").with_(trajectory=FunctionTrajectory(lambda t: Ellipse()(t)), name="user")
    with pytest.raises(InputError, match="cannot be sent to another process"):
        monte_carlo(user, runs=2, duration=0.5, workers=2, engine="processes")
    assert monte_carlo(user, runs=2, duration=0.5, workers=2).where == "2 threads"  # auto: threads
    with pytest.raises(InputError, match="expected 'local' or a scheduler address"):
        monte_carlo("test4", runs=2, duration=0.5, dask="not an address")


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def dask_cluster(tmp_path_factory):
    """A real scheduler and two worker processes on localhost, started with Dask's own commands."""
    import distributed  # noqa: F401 - in the [dev] extra (a missing one fails, never skips)
    dask_cmd = shutil.which("dask", path=str(Path(sys.executable).parent)) or shutil.which("dask")
    assert dask_cmd, "the dask command is installed with dask[distributed]"
    folder = tmp_path_factory.mktemp("dask")
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    env = {**os.environ, "DASK_DISTRIBUTED__WORKER__DAEMON": "False"}
    log = open(folder / "cluster.log", "w")
    procs = [subprocess.Popen([dask_cmd, "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
                              stdout=log, stderr=subprocess.STDOUT, env=env, cwd=folder)]
    try:
        procs.append(subprocess.Popen([dask_cmd, "worker", address, "--nworkers", "2", "--nthreads", "1",
                                       "--no-dashboard", "--local-directory", str(folder)],
                                      stdout=log, stderr=subprocess.STDOUT, env=env, cwd=folder))
        from distributed import Client

        deadline = time.monotonic() + 60
        while True:
            try:
                with Client(address, timeout=5) as c:
                    if len(c.nthreads()) >= 2:
                        break
            except OSError:
                pass
            if time.monotonic() > deadline or any(p.poll() is not None for p in procs):
                log.flush()
                raise RuntimeError("the Dask cluster did not start: " + (folder / "cluster.log").read_text()[-2000:])
            time.sleep(0.5)
        yield address
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in reversed(procs):
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
        log.close()


@pytest.mark.slow
def test_a_study_on_a_real_dask_cluster_gives_the_threads_rows(dask_cluster, threaded):
    on_dask = monte_carlo("test4", runs=12, duration=3.5, seed=7, dask=dask_cluster)
    assert on_dask.where == f"Dask at {dask_cluster} (2 worker threads)"
    _same_rows(on_dask, threaded)


@pytest.mark.slow
def test_the_cli_runs_a_study_on_dask_with_progress_and_the_same_csv(dask_cluster, tmp_path):
    base = [sys.executable, "-m", "a4wd1_codegen", "montecarlo", "--scenario", "test2", "--runs", "10",
            "--duration", "1.5", "--seed", "3", "--eta", "1.0"]
    d = subprocess.run(base + ["--dask", dask_cluster, "--csv", str(tmp_path / "d.csv")], capture_output=True, text=True)
    assert d.returncode == 0, d.stderr[-2000:]
    assert "10/10 runs" in d.stderr and f"Dask at {dask_cluster}" in d.stdout
    t = subprocess.run(base + ["--workers", "1", "--quiet", "--csv", str(tmp_path / "t.csv")], capture_output=True,
                       text=True)
    assert t.returncode == 0, t.stderr[-2000:]
    assert (tmp_path / "d.csv").read_text() == (tmp_path / "t.csv").read_text()


@pytest.mark.slow
def test_a_local_dask_cluster_and_an_unreachable_scheduler(threaded):
    local = monte_carlo("test4", runs=12, duration=3.5, seed=7, dask="local", workers=2)
    assert local.where.startswith("a local Dask cluster")
    _same_rows(local, threaded)
    port = _free_port()  # nothing listens there
    res = subprocess.run([sys.executable, "-m", "a4wd1_codegen", "montecarlo", "--runs", "2", "--duration", "0.5",
                          "--dask", f"tcp://127.0.0.1:{port}", "--quiet"], capture_output=True, text=True, timeout=120)
    assert res.returncode == 2 and "cannot reach the Dask scheduler" in res.stderr, res.stderr[-500:]


@pytest.mark.slow
def test_processes_from_the_fork_server_give_the_serial_rows():
    """Worker processes (from a fork server, as other threads run in a test session) compute the
    serial rows exactly. How much faster they are is measured by `make bench`, not asserted here."""
    one = monte_carlo("test4", runs=24, duration=5.0, seed=1, workers=1)
    two = monte_carlo("test4", runs=24, duration=5.0, seed=1, workers=2, engine="processes")
    _same_rows(one, two)


def test_a_diverging_study_counts_on_every_engine():
    a = monte_carlo("test4", runs=4, duration=1.0, seed=1, eta=1e6, workers=2, engine="processes")
    b = monte_carlo("test4", runs=4, duration=1.0, seed=1, eta=1e6, workers=1)
    assert a.all_diverged and b.all_diverged
    assert math.isnan(a.final_error[0]) and math.isnan(b.final_error[0])
