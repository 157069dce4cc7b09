"""Monte-Carlo robustness study: many closed-loop runs with sampled plants and perturbations.

Run ``i`` draws from ``SeedSequence(seed).spawn(runs)[i]``: the plant's inertial parameters
(d, m_c, m_w, m_m, I_c, I_w), each scaled by a factor uniform in ``[1 - uncertainty,
1 + uncertainty]`` (redrawn until the mass matrix is positive definite), and a seeded random
perturbation bounded by ``eta``. The geometry (r, L, f_G) is taken as measured, and the
controller keeps the nominal model. Runs are independent of the thread that executes them, so
a seeded study is reproducible with any number of workers, and every run can be replayed with
:func:`a4wd1_codegen.simulate` (``MonteCarloResult.scenario_of``).

The runs execute in batches (:class:`Study`), on worker processes by default (each core runs
its own Python, so nothing serializes them), on threads of this process (the compiled loop
releases the GIL, the Python around it does not), or on a Dask cluster
(:mod:`a4wd1_codegen.studies.cluster`).
"""

from __future__ import annotations

import io
import math
import os
import sys
import time
import uuid
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import numpy as np

from ..artifacts import load, manifest
from ..checks import friction, positive
from ..engine import (
    MAX_STEPS,
    XI_BYTES_PER_STEP,
    check_budget,
    check_rk4_step,
    default_step,
    fastest_rate,
    half_step_times,
    pad_rows,
    rk4_run,
    stage_rows,
    step_inputs,
    steps_for,
    time_grid,
)
from ..errors import InputError, SimulationError, StaleArtifactError
from ..iohelpers import atomic_write_text
from ..native import evaluate
from ..params import Params
from ..plan import RunPlan, closed_loop_start, runs_own_controller
from ..plots import plot_montecarlo
from ..scenarios import Scenario, get_scenario
from ..signals import NoPerturbation, RandomPerturbation
from .cluster import batches, run_on_dask

#: the most threads a study starts (the C releases the GIL; more than the cores gains nothing)
MAX_WORKERS = 256
#: the statistic "max |e| after" starts here [s] (the paper's Test 2 claim)
AFTER = 3.0
#: the error history is kept every this many steps
DECIMATE = 10


@dataclass(frozen=True)
class MonteCarloResult:
    """One row per run (``params``, ``max_error``, ...) and the decimated error histories."""

    scenario: Scenario
    seeds: np.ndarray  # (runs,) the perturbation seed of each run
    params: np.ndarray  # (runs, 9) sampled plant parameters
    max_error: np.ndarray  # (runs,) max |e| [m]
    max_error_after: np.ndarray  # (runs,) max |e| from AFTER seconds on [m]
    final_error: np.ndarray  # (runs,) |e| at the end [m]
    max_torque: np.ndarray  # (runs,) max |tau| [N m]
    t: np.ndarray  # (K,) times of the history [s]
    error: np.ndarray  # (runs, K) |e| history [m]
    eta_bound: float
    uncertainty: float
    duration: float
    dt: float
    wall_time: float
    workers: int
    where: str = ""  # the engine and workers, e.g. "2 processes", "Dask at tcp://10.0.0.5:8786 (4 workers)"

    @property
    def runs(self) -> int:
        return self.params.shape[0]

    @property
    def throughput(self) -> float:
        """Simulated robot-seconds per wall-clock second."""
        return self.runs * self.duration / self.wall_time

    def scenario_of(self, i: int) -> Scenario:
        """Run ``i`` as a scenario that :func:`simulate` replays exactly (with the study's step)."""
        pert = RandomPerturbation(bound=self.eta_bound, seed=int(self.seeds[i]), horizon=self.duration + 1.0) \
            if self.eta_bound > 0 else NoPerturbation()
        cls = type(self.scenario.plant_params())
        return self.scenario.with_(name=f"{self.scenario.name}-mc{i}", perturbation=pert,
                                   plant=cls.from_vector(self.params[i]), controller=self.scenario.controller_params(),
                                   dt=self.dt)

    def to_csv(self, path: str) -> None:
        buf = io.StringIO()
        names = type(self.scenario.plant_params()).NAMES
        buf.write(",".join(["run", "eta_seed", *names, "max_e", f"max_e_after_{AFTER:g}s", "final_e", "max_tau"]) + "\n")
        for i in range(self.runs):
            vals = [str(i), str(int(self.seeds[i]))] + [f"{v:.10g}" for v in self.params[i]] + \
                   [f"{self.max_error[i]:.10g}", f"{self.max_error_after[i]:.10g}", f"{self.final_error[i]:.10g}",
                    f"{self.max_torque[i]:.10g}"]
            buf.write(",".join(vals) + "\n")
        atomic_write_text(path, buf.getvalue())

    def plot(self, path: str) -> None:
        plot_montecarlo(self.t, self.error, self.final_error, path,
                        f"{self.scenario.name}: {self.runs} runs, plant ±{100 * self.uncertainty:g} %, "
                        f"|eta| <= {self.eta_bound:g} m/s^2")

    @property
    def diverged(self) -> np.ndarray:
        """(runs,) bool: the run's state or torque became non-finite."""
        return ~(np.isfinite(self.max_error) & np.isfinite(self.final_error) & np.isfinite(self.max_torque))

    @property
    def all_diverged(self) -> bool:
        return bool(self.diverged.all())

    def summary(self) -> str:
        """Statistics over the runs that stayed finite, and how many did not. A study whose every
        run diverged has no statistics: it says so (the CLI then exits 1)."""
        head = (f"{self.runs} runs of {self.duration:g} s at dt = {self.dt:g} s on {self.where or self.workers} in "
                f"{self.wall_time:.2f} s: {self.throughput:.0f} robot-seconds per second")
        bad = int(self.diverged.sum())
        if bad == self.runs:
            return head + f"\nall {self.runs} runs diverged (non-finite state or torque): no statistics"
        ok = ~self.diverged
        q = np.quantile(self.final_error[ok], [0.5, 0.95, 1.0])
        lines = [head,
                 f"final |e|: median {q[0] * 1e3:.2f} mm, 95 % {q[1] * 1e3:.2f} mm, max {q[2] * 1e3:.2f} mm; "
                 f"max |e| over the runs {self.max_error[ok].max() * 1e3:.1f} mm; max |tau| {self.max_torque[ok].max():.3f} N m",
                 f"max |e| after {AFTER:g} s: median {np.median(self.max_error_after[ok]) * 1e3:.2f} mm, "
                 f"95 % {np.quantile(self.max_error_after[ok], 0.95) * 1e3:.2f} mm, max {self.max_error_after[ok].max() * 1e3:.2f} mm"
                 if np.isfinite(self.max_error_after[ok]).all() else
                 f"max |e| after {AFTER:g} s: none, the runs end at {self.duration:g} s (run at least {AFTER:g} s for it)"]
        if bad:
            lines.append(f"{bad} of {self.runs} runs diverged (non-finite state or torque) and are left out of these statistics")
        return "\n".join(lines)


#: the parameters a study samples: the inertial ones (the geometry is measured)
UNCERTAIN = ("d", "m_c", "m_w", "m_m", "I_c", "I_w", "I_wz")


def sample_params(nominal: Params, uncertainty: float, rng: np.random.Generator,
                  mu_range: tuple[float, float] | None = None) -> Params:
    """Nominal parameters, the :data:`UNCERTAIN` ones scaled by factors uniform in [1 - u, 1 + u],
    and on a skid-steer plant mu uniform in ``mu_range``, redrawn until valid."""
    base = nominal.as_vector()
    mask = np.array([n in UNCERTAIN for n in nominal.NAMES])
    for _ in range(100):
        factors = rng.uniform(1.0 - uncertainty, 1.0 + uncertainty, size=base.size)
        p = np.where(mask, base * factors, base)
        if mu_range is not None:
            p[nominal.NAMES.index("mu")] = rng.uniform(*mu_range)
        try:
            return type(nominal).from_vector(p)
        except InputError:
            continue
    raise InputError(f"uncertainty = {uncertainty}: no valid plant found in 100 draws")


ROW_FIELDS = ("max_e", "max_after", "fin_e", "max_tau")
#: the shared tables of the study this process works on (see :meth:`Study._tables`)
_TABLES: dict[str, dict] = {}


@dataclass
class Study:
    """Everything a batch of runs needs, and nothing tied to a process: it is sent as it is to
    worker processes and Dask workers, which each build the shared tables once (lazily)."""

    scenario: Scenario
    params: np.ndarray
    seeds: np.ndarray
    ctrl: np.ndarray
    gains: np.ndarray
    eta_bound: float
    n_steps: int
    dt: float
    backend: str
    suffix: str
    own: bool
    token: str = field(default_factory=lambda: uuid.uuid4().hex)  # names the study in a worker's cache
    generated: str = field(default_factory=lambda: manifest()["inputs_sha256"])  # the client's generated code

    @property
    def runs(self) -> int:
        return self.params.shape[0]

    @property
    def keep(self) -> np.ndarray:
        return np.arange(0, self.n_steps + 1, DECIMATE)

    def _tables(self) -> dict:
        """The generated functions and the tables shared by every run: built once per process
        (a worker that receives many batches of one study builds them for the first)."""
        tab = _TABLES.get(self.token)
        if tab is None:
            mine = manifest()["inputs_sha256"]
            if mine != self.generated:
                raise StaleArtifactError(f"this worker's generated code ({mine[:12]}) is not the study's "
                                         f"({self.generated[:12]}): install the same a4wd1-codegen on every worker")
            scn, dt, n_steps = self.scenario, self.dt, self.n_steps
            F = load(self.backend, model=scn.plant_model)
            chunk = F["rk4_chunk" + self.suffix].size2_in(1)
            n_pad = -(-n_steps // chunk) * chunk
            tab = {
                "F": F,
                "n_pad": n_pad,
                # the reference at the asked times only (the last chunk padded with its last row)
                "REF": pad_rows(step_inputs(scn.with_(perturbation=NoPerturbation()), 0.0, dt, n_steps)[0], n_pad),
                "y_d": scn.trajectory.table(np.arange(n_steps + 1) * dt)[:, :2],
                "th": half_step_times(0.0, dt, n_steps),
                "after": np.arange(n_steps + 1) * dt >= AFTER - 1e-12,
                "nominal": type(scn.plant_params()),
            }
            _TABLES.clear()  # one study at a time per process
            _TABLES[self.token] = tab
        return tab

    def run(self, indices: list[int] | range) -> dict[str, np.ndarray]:
        """The rows of the runs ``indices``: each run depends on its index only (its sampled plant
        and its perturbation seed), not on the batch, process or machine that runs it."""
        tab = self._tables()
        F, n_steps, after = tab["F"], self.n_steps, tab["after"]
        cls = tab["nominal"]
        idx = list(indices)
        out = {k: np.empty(len(idx)) for k in ROW_FIELDS}
        out["hist"] = np.empty((len(idx), self.keep.size))
        for j, i in enumerate(idx):
            pert = RandomPerturbation(bound=self.eta_bound, seed=int(self.seeds[i]), horizon=n_steps * self.dt + 1.0) \
                if self.eta_bound > 0 else NoPerturbation()
            ETA = pad_rows(stage_rows(pert(tab["th"])), tab["n_pad"])
            p = self.params[i]
            xi0 = closed_loop_start(F, self.scenario, cls.from_vector(p), self.ctrl, own_controller=self.own)
            XI, TAU, Y = rk4_run(F, tab["REF"], ETA, xi0, self.gains, p, self.ctrl, self.dt, n_steps, suffix=self.suffix)
            y = np.vstack([Y[:n_steps], evaluate(F, "output", XI[n_steps, :cls.N_Q], p)[0]])
            en = np.hypot(*(y - tab["y_d"]).T)
            ok = bool(np.all(np.isfinite(en)) and np.all(np.isfinite(TAU[:n_steps])))
            out["max_e"][j] = en.max() if ok else math.nan
            out["max_after"][j] = en[after].max() if ok and after.any() else math.nan
            out["fin_e"][j] = en[-1] if ok else math.nan
            out["max_tau"][j] = np.abs(TAU[:n_steps]).max() if ok else math.nan
            out["hist"][j] = en[self.keep]
        return out


def _picklable(obj) -> bool:
    import pickle

    try:
        pickle.dumps(obj)
    except Exception:  # noqa: BLE001 - any failure means: it cannot go to another process
        return False
    return True


#: the ways a study runs: threads of this process, processes of this machine, a Dask cluster
ENGINES = ("threads", "processes", "dask")


def _fork_is_safe() -> bool:
    """This process runs one thread and can fork (forking a process that runs threads can deadlock)."""
    import multiprocessing as mp
    import threading

    return threading.active_count() == 1 and "fork" in mp.get_all_start_methods()


def _process_context():
    """fork when it is safe (fast: the workers inherit the loaded library); otherwise forkserver:
    a clean server process, started once per session with this module imported, forks the
    workers (a script that calls this must then guard its main code with
    ``if __name__ == "__main__":``, as for any multiprocessing program)."""
    import multiprocessing as mp

    methods = mp.get_all_start_methods()
    if _fork_is_safe():
        return mp.get_context("fork")
    if "forkserver" in methods:
        ctx = mp.get_context("forkserver")
        ctx.set_forkserver_preload([__name__])
        return ctx
    return mp.get_context("spawn")


def _parent_gone(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    except OSError:
        return False
    return False


#: the study a worker process runs its batches of (set once, by :func:`_worker_start`)
_WORKER_STUDY: list[Study] = []


def _worker_run(batch: range) -> dict[str, np.ndarray]:
    """A batch of the study this worker process was started with."""
    return _WORKER_STUDY[0].run(batch)


def _worker_start(parent: int, study: Study | None = None) -> None:
    """The initializer of a worker process: the ``study`` it runs batches of (sent once, when
    the worker starts, so that each batch sent to it is a range of a few bytes), the default
    SIGTERM and SIGINT (a fork inherits the command line's handlers, under which a worker
    outlives a signal meant to end it), and an end when the study's process ``parent`` ends,
    however it ends.

    A worker forked by ``parent`` itself asks the kernel (Linux: PR_SET_PDEATHSIG) for SIGTERM
    when its parent dies. A worker of a fork server (whose parent is the server, which lives
    as long as any worker does) or of a system without that watches ``parent`` from a thread
    (a pidfd where there is one) and ends itself by SIGTERM when it is gone."""
    import signal
    import threading

    if study is not None:
        _WORKER_STUDY[:] = [study]
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, signal.SIG_DFL)
    if os.getppid() == parent and sys.platform.startswith("linux"):
        import ctypes

        try:
            armed = ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGTERM), 0, 0, 0) == 0  # PR_SET_PDEATHSIG
        except (OSError, AttributeError):
            armed = False
        if armed:
            if os.getppid() != parent:  # the parent died before the signal was armed
                os._exit(1)
            return
    try:
        pidfd = os.pidfd_open(parent)
    except ProcessLookupError:
        os._exit(1)
    except (AttributeError, OSError):
        pidfd = None
    if pidfd is None and _parent_gone(parent):
        os._exit(1)

    def watch() -> None:
        if pidfd is not None:
            import select

            select.select([pidfd], [], [])  # readable once the process has ended
        else:
            while not _parent_gone(parent) and os.getppid() != 1:
                time.sleep(0.5)
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(10.0)  # a handler that cleans up (a build's) ends the process meanwhile
        os._exit(1)

    threading.Thread(target=watch, name="a4wd1-parent-watch", daemon=True).start()


#: how long an abandoned study's process pool may take to end its running batches before its
#: workers are ended by force [s]
STOP_GRACE = 10.0


def _stop_processes(pool) -> None:
    """End a process pool's workers (the study is abandoned: an interrupt, a failure) without
    the batches still queued for them: no other batch starts, the running ones may finish
    within :data:`STOP_GRACE` s, and a worker still running then is ended by force. Ending a
    worker while it writes its batch's rows (seven runs of Test 4 for 20 s: 112 kB) leaves a part of a
    message in the pool's result pipe, which its manager thread then waits on for good, and the
    pool's shutdown with it."""
    manager = getattr(pool, "_executor_manager_thread", None)  # (shutdown forgets them)
    procs = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    if manager is not None:
        manager.join(STOP_GRACE)
        if not manager.is_alive():
            return
    for p in procs:
        if p.is_alive():
            p.terminate()
    for p in procs:
        p.join(5.0)
        if p.is_alive():
            p.kill()
            p.join()


def execute(study: Study, engine: str, workers: int, dask: str | None = None, progress: bool = False
            ) -> tuple[dict[str, np.ndarray], int, str]:
    """Run every run of ``study`` on ``engine``; the rows, the number of workers and where.

    Worker processes end with this process, however it ends (see :func:`_worker_start`); if the
    study is abandoned (an interrupt, SIGTERM raised as an exception, a failed batch) they are
    ended at once and the queued batches dropped. The progress line is ended before anything
    else is printed."""
    rows = {k: np.empty(study.runs) for k in ROW_FIELDS}
    rows["hist"] = np.empty((study.runs, study.keep.size))
    done = [0]
    line_open = [False]

    def collect(batch: range, part: dict[str, np.ndarray]) -> None:
        for k in rows:
            rows[k][batch.start:batch.stop] = part[k]
        done[0] += len(batch)
        if progress:
            pct = 100 * done[0] // study.runs
            line_open[0] = True
            sys.stderr.write(f"\rmonte carlo [{'#' * (pct // 5):<20}] {done[0]}/{study.runs} runs")
            sys.stderr.flush()

    try:
        if engine == "dask":
            n_workers, where = run_on_dask(study, dask or "local", workers, collect)
        else:
            parts = batches(study.runs, workers)
            if engine == "processes" and workers > 1:
                from concurrent.futures import ProcessPoolExecutor, as_completed
                from concurrent.futures.process import BrokenProcessPool

                # the study goes to each worker once, at its start: a batch sent as the study's
                # bound method (34 kB for Test 4) filled the pipe to the workers, and once they
                # were ended on an interrupt, the pool's feeder thread could block writing to it
                # for good, and the pool's shutdown with it (seen twice on a loaded two-core machine)
                pool = ProcessPoolExecutor(max_workers=workers, mp_context=_process_context(),
                                           initializer=_worker_start, initargs=(os.getpid(), study))
                try:
                    futs = {pool.submit(_worker_run, b): b for b in parts}
                    for fut in as_completed(futs):
                        collect(futs[fut], fut.result())
                except BrokenProcessPool:
                    _stop_processes(pool)
                    raise SimulationError("a worker process of the Monte Carlo died (in a script, guard the main "
                                          "code with `if __name__ == '__main__':`); or use engine='threads'") from None
                except BaseException:
                    _stop_processes(pool)
                    raise
                pool.shutdown(wait=True)
                where = f"{workers} processes"
            else:
                threads = ThreadPoolExecutor(max_workers=workers)
                try:
                    running = [threads.submit(study.run, b) for b in parts]
                    for b, fut in zip(parts, running):
                        collect(b, fut.result())
                except BaseException:
                    threads.shutdown(wait=True, cancel_futures=True)  # the batches running finish; no others start
                    raise
                threads.shutdown(wait=True)
                where = f"{workers} thread{'s' if workers > 1 else ''}"
            n_workers = workers
    finally:
        if line_open[0]:
            sys.stderr.write("\n")
            sys.stderr.flush()
    return rows, n_workers, where


def _check_total(runs: int, n_steps: int) -> None:
    if runs * n_steps > MAX_STEPS:
        raise InputError(f"runs x duration / dt = {runs} x {n_steps} steps is more than the {MAX_STEPS:.0e} "
                         "this tool runs in one request: fewer runs, a shorter duration or a larger dt")


def monte_carlo(
    scenario: str | Scenario | RunPlan = "test4",
    *,
    runs: int = 1000,
    duration: float = 20.0,
    dt: float | None = None,
    uncertainty: float = 0.2,
    mu_range: tuple[float, float] | None = None,
    eta: float | None = None,
    workers: int | None = None,
    seed: int = 0,
    backend: str = "c",
    progress: bool = False,
    engine: str = "auto",
    dask: str | None = None,
) -> MonteCarloResult:
    """Run ``runs`` seeded closed-loop simulations of ``scenario`` in parallel (see module doc).

    ``dt`` defaults to the scenario's step (smaller on a skid-steer plant, see
    :func:`~a4wd1_codegen.engine.default_step`); ``mu_range = (lo, hi)`` samples a skid-steer
    plant's friction coefficient uniformly.

    ``engine``: ``"threads"`` (this process), ``"processes"`` (``workers`` processes of this
    machine), ``"dask"`` (the cluster at ``dask``: ``"tcp://host:8786"``, or ``"local"`` for a
    ``LocalCluster`` of ``workers`` processes started for the study), or ``"auto"``: Dask when
    ``dask`` is given, else processes when ``workers > 1``, this process runs no other thread (so
    that forking it is safe) and the study can be sent to another process (a scenario of
    built-in signals), else threads. The rows are the same on every
    engine and for any number of workers."""
    if isinstance(scenario, RunPlan):  # a resolved run: its plant is the nominal one, its step the default
        plan = scenario
        scn = plan.scenario.with_(plant=plan.plant, controller=plan.controller)
        dt = plan.dt if dt is None else dt
    else:
        scn = get_scenario(scenario)
    nominal = scn.plant_params()
    if mu_range is not None:
        if "mu" not in nominal.NAMES:
            raise InputError(f"mu_range = {mu_range!r}: the {nominal.MODEL} plant has no friction; use a skid_steer scenario")
        try:
            lo, hi = (friction(v, "mu_range entry") for v in mu_range)
        except (TypeError, ValueError):
            raise InputError(f"mu_range = {mu_range!r}: expected two numbers (lo, hi)") from None
        if lo > hi:
            raise InputError(f"mu_range = {mu_range!r}: needs lo <= hi")
        mu_range = (lo, hi)
    if isinstance(runs, bool) or not isinstance(runs, (int, np.integer)) or runs < 1:
        raise InputError(f"runs = {runs!r}: must be an integer >= 1")
    duration = positive(duration, "duration")
    dt = None if dt is None else positive(dt, "dt")
    if not (0.0 <= uncertainty < 1.0):
        raise InputError(f"uncertainty = {uncertainty}: must be in [0, 1)")
    eta_bound = float(scn.perturbation.bound if eta is None else eta)
    if not math.isfinite(eta_bound) or eta_bound < 0:
        raise InputError(f"eta = {eta}: must be finite and >= 0")
    if workers is None:
        workers = os.cpu_count() or 1
    if isinstance(workers, bool) or not isinstance(workers, (int, np.integer)) or not 1 <= workers <= MAX_WORKERS:
        raise InputError(f"workers = {workers!r}: must be an integer from 1 to {MAX_WORKERS}")
    workers = int(min(workers, runs))
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or not 0 <= seed < 2**128:
        raise InputError(f"seed = {seed!r}: must be an integer from 0 to 2**128 - 1")
    if engine not in ("auto", *ENGINES):
        raise InputError(f"unknown engine {engine!r}: expected auto, {', '.join(ENGINES)}")
    if dask is not None and engine not in ("auto", "dask"):
        raise InputError(f"dask = {dask!r} needs engine 'dask' (or 'auto'), not {engine!r}")
    if engine == "auto":
        engine = "dask" if dask is not None else \
            ("processes" if workers > 1 and _fork_is_safe() and _picklable(scn) else "threads")
    elif engine == "processes" and workers > 1 and not _picklable(scn):
        raise InputError(f"scenario {scn.name!r} holds a Python function that cannot be sent to another process: "
                         "use engine='threads'")

    load(backend, model=scn.plant_model)  # checked (and compiled) here, once, before any worker starts
    suffix = "" if scn.plant_model == scn.controller_model else f"_ctrl_{scn.controller_model}"
    own = runs_own_controller(scn)
    # bounded work, before any per-run work: the step only shrinks below, so these are lower bounds
    n_min = steps_for(duration, scn.dt if dt is None else dt)
    _check_total(runs, n_min)
    check_budget(runs * ((n_min // DECIMATE + 1) * 8 + 400), 1, f"{runs} runs of {n_min} steps")
    children = np.random.SeedSequence(seed).spawn(runs)
    rngs = [np.random.default_rng(c) for c in children]
    params = np.array([sample_params(nominal, uncertainty, rng, mu_range).as_vector() for rng in rngs])
    seeds = np.array([int(rng.integers(0, 2**31 - 1)) for rng in rngs])
    # the step: stable for the stiffest of the sampled plants (so a replay of any run takes the same)
    lam = max(fastest_rate(type(nominal).from_vector(p_)) for p_ in params) if not nominal.CONSTRAINED else 0.0
    if dt is not None:
        check_rk4_step(dt, lam, f"the stiffest sampled {nominal.MODEL} plant")
    else:
        dt = default_step(scn, nominal, lam)
    n_steps, dt = time_grid(duration, dt)
    _check_total(runs, n_steps)
    # the kept error histories, plus the arrays of the runs in flight and the shared reference
    check_budget(runs * (n_steps // DECIMATE + 1) * 8 + (workers + 1) * n_steps * XI_BYTES_PER_STEP, 1,
                 f"{runs} runs of {n_steps} steps")
    study = Study(scn, params, seeds, scn.controller_params().as_vector(), scn.gains.as_vector(), eta_bound,
                  n_steps, float(dt), backend, suffix, own)
    t0 = time.perf_counter()
    rows, n_workers, where = execute(study, engine, workers, dask, progress)
    wall = time.perf_counter() - t0
    return MonteCarloResult(scn, seeds, params, rows["max_e"], rows["max_after"], rows["fin_e"], rows["max_tau"],
                            study.keep * dt, rows["hist"], eta_bound, float(uncertainty), n_steps * dt, float(dt), wall,
                            n_workers, where)
