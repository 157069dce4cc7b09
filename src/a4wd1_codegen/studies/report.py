"""The paper's Tests 1-4: figures, the claimed-versus-measured table and the gain analysis.

Every number in the report is computed here from a simulation or from the gains; none is typed.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..artifacts import load
from ..contract import MU_ESTIMATE
from ..errors import InputError
from ..gains import GainAnalysis
from ..iohelpers import ReportFolder, atomic_write, figure_format
from ..params import Params, RigidBodyParams
from ..plots import _figure, new_figure, plot_run, plot_torques, save_figure
from ..scenarios import PAPER_TESTS, get_scenario
from ..simulate import SimResult, simulate

#: "error eliminated": |e| stays below this [m] (1 % of the ellipse's smaller diameter ~ 1.2 m)
TOL_ELIMINATED = 0.01
TOL_FINE = 0.001


@dataclass(frozen=True)
class TestRow:
    """One row of the claimed-versus-measured table."""

    name: str
    gains: str
    claim_seconds: float
    claim_text: str
    settle_1cm: float
    settle_1mm: float
    max_error: float
    max_error_after_claim: float
    final_error: float
    max_torque: float
    analysis: GainAnalysis

    @property
    def claim_holds(self) -> bool:
        """The claim holds if |e| stays under 1 cm from the claimed time on."""
        return self.max_error_after_claim < TOL_ELIMINATED


def measure(res: SimResult) -> TestRow:
    scn = res.scenario
    if scn.claim is None:
        raise InputError(f"scenario {scn.name!r} has no paper claim to measure")
    en = res.error_norm
    after = en[res.t >= scn.claim.seconds]
    return TestRow(
        name=scn.name,
        gains=scn.gains.describe(),
        claim_seconds=scn.claim.seconds,
        claim_text=scn.claim.text,
        settle_1cm=res.settling_time(TOL_ELIMINATED),
        settle_1mm=res.settling_time(TOL_FINE),
        max_error=float(en.max()),
        max_error_after_claim=float(after.max()) if after.size else math.nan,
        final_error=float(en[-1]),
        max_torque=float(np.abs(res.tau).max()),
        analysis=scn.gains.axis(0),
    )


def _fmt_t(x: float) -> str:
    return "never" if math.isinf(x) else f"{x:.2f} s"


def _poles(a: GainAnalysis) -> str:
    parts = []
    for z in a.poles:
        if abs(z.imag) < 1e-9:
            parts.append(f"{z.real:.3f}")
        elif z.imag > 0:
            parts.append(f"{z.real:.3f} ± {z.imag:.3f}j")
    return ", ".join(parts)


def table_markdown(rows: list[TestRow]) -> str:
    head = ("| test | gains | paper claims | settles to 1 cm | to 1 mm | max \\|e\\| after the claimed time | "
            "final \\|e\\| | linearised poles (s³ + k_d s² + k_p s + k_i γ) | Routh–Hurwitz | claim |\n"
            "|---|---|---|---|---|---|---|---|---|---|\n")
    lines = []
    for r in rows:
        lines.append(
            f"| {r.name} | {r.gains} | {r.claim_text} | {_fmt_t(r.settle_1cm)} | {_fmt_t(r.settle_1mm)} | "
            f"{r.max_error_after_claim * 1e3:.1f} mm | {r.final_error * 1e3:.2f} mm | {_poles(r.analysis)} | "
            f"{r.analysis.verdict()} | {'holds' if r.claim_holds else 'does not hold'} |"
        )
    return head + "\n".join(lines) + "\n"


#: the report of ``a4wd1 report`` and every file it writes beside it
REPORT = "report.md"
FILES = (*(f"{name}{tail}" for name in PAPER_TESTS for tail in (".png", "_torques.png", ".csv")),
         "models.png", "skid_steer.png", REPORT)


def _where(out: Path | Callable[[str], Path]) -> Callable[[str], Path]:
    """Where a file of the report goes: into the folder ``out``, or where ``out(name)`` says."""
    return out if callable(out) else (lambda name: Path(out) / name)


def run_report(out: str | Path, backend: str = "c", progress: bool = False) -> list[TestRow]:
    """Simulate Tests 1-4, write :data:`FILES` (``testN.png``, ``testN_torques.png``, ``testN.csv``,
    the models' figures and ``report.md``) into ``out`` as one set; the folder and every name in
    it are checked before the first run (:class:`~a4wd1_codegen.iohelpers.ReportFolder`)."""
    with ReportFolder(out, FILES) as rep:
        rows = _write_report(rep, backend, progress)
        rep.commit()
    return rows


def _write_report(rep: ReportFolder, backend: str, progress: bool) -> list[TestRow]:
    rows = []
    runs: dict[str, SimResult] = {}
    for name in PAPER_TESTS:
        res = runs[name] = simulate(name, backend=backend, progress=progress)
        plot_run(res, str(rep.path(f"{name}.png")))
        plot_torques(res, str(rep.path(f"{name}_torques.png")))
        res.to_csv(str(rep.path(f"{name}.csv")))
        rows.append(measure(res))
    md = ["# Paper Tests 1-4: claimed against measured", "",
          "Written by `python -m a4wd1_codegen report`. Scenarios, trajectory and initial conditions:",
          "see `a4wd1_codegen/scenarios.py` and the README. \"Settles to 1 cm\" is the first time after",
          "which |e| stays below 1 cm; the claim holds if |e| < 1 cm from the claimed time on.", "",
          table_markdown(rows), ""]
    for name, r in zip(PAPER_TESTS, rows):
        scn = get_scenario(name)
        a = r.analysis
        md += [f"## {name} ({scn.claim.figures if scn.claim else ''})", "",
               f"* {scn.description}; perturbation: {scn.perturbation.describe()}",
               f"* characteristic polynomial s³ + {a.coefficients[1]:g} s² + {a.coefficients[2]:g} s + {a.coefficients[3]:g}; "
               f"Routh first column {', '.join(f'{v:.4g}' for v in a.routh_first_column)}: {a.verdict()}; "
               f"slowest decay rate {a.decay_rate:.4f} 1/s (2 % settling of the linearised error ≈ {_fmt_t(a.settling_time_2pct)})",
               f"* measured: max |e| {r.max_error * 1e3:.1f} mm, final |e| {r.final_error * 1e3:.3f} mm, max |τ| {r.max_torque:.3f} N m",
               "", f"![{name}]({name}.png)", ""]
    md += models_section(rep.path, backend, runs)
    md += skid_section(rep.path, backend)
    rep.write_text(REPORT, "\n".join(md))
    return rows


def _bias_coefficient(F, p: np.ndarray) -> float:
    """kappa in n = kappa [dphi_L (dphi_R - dphi_L), dphi_R (dphi_L - dphi_R)], from the generated functions."""
    x = np.array([0.0, 0.0, 0.0, 0.0, 2.0, 1.0])
    dd0 = np.asarray(F["forward_dynamics"](x, np.zeros(2), p)).reshape(-1)[4:]
    n = -np.asarray(F["reduced_inertia"](x[:4], p)) @ dd0  # tau = SMS ddelta + n with tau = 0
    return float(n[0] / (x[5] * (x[4] - x[5])))


def models_section(out: Path | Callable[[str], Path], backend: str = "c", done: dict[str, SimResult] | None = None) -> list[str]:
    """The paper's lumped model (39) against the rigid-body model: inertia, bias, torques, tracking.

    ``done`` holds runs already simulated (by name), which are not simulated again."""
    Fp, Fr = load(backend, "paper"), load(backend, "rigid_body")
    pp, pr = Params.paper(), RigidBodyParams.paper()
    Sp = np.asarray(Fp["reduced_inertia"](np.zeros(4), pp.as_vector()))
    Sr = np.asarray(Fr["reduced_inertia"](np.zeros(4), pr.as_vector()))
    done = done or {}
    runs = {name: done.get(name) or simulate(name, backend=backend)
            for name in ("test2", "test2-rigid-matched", "test2-rigid", "test3", "test3-rigid")}

    def tau_stats(r: SimResult) -> str:
        half = r.t >= r.t[-1] / 2
        return f"{np.abs(r.tau).max():.4f} N m max, {np.sqrt(np.mean(r.tau[half] ** 2)):.4f} N m RMS (second half)"

    plot_models(runs, _where(out)("models.png"))
    md = ["## The paper's lumped model (39) and the rigid-body model", "",
          "The rigid-body model assembles K from the platform, the four wheels at (±a, ±l) and the arm mass at F",
          "(`derive/models/`); the controller is built on the model it is given. Plant and controller parameters:",
          f"the paper preset, with a = {pr.a} m and I_wz = {pr.I_wz:.4g} kg m² for the rigid body.", "",
          "| | lumped (39) | rigid body |", "|---|---|---|",
          f"| yaw inertia about G [kg m²] | I = I_c + 4 I_w = {pp.I:.4g} | "
          f"I_c + 4 m_w (a² + l²) + 4 I_wz + m_m f_G² = {pr.yaw_inertia:.4g} ({pr.yaw_inertia / pp.I:.1f}×) |",
          f"| SᵀMS [kg m²] | [[{Sp[0, 0]:.4g}, {Sp[0, 1]:.4g}], [{Sp[1, 0]:.4g}, {Sp[1, 1]:.4g}]] | "
          f"[[{Sr[0, 0]:.4g}, {Sr[0, 1]:.4g}], [{Sr[1, 0]:.4g}, {Sr[1, 1]:.4g}]] |",
          f"| bias n = κ [φ̇_L(φ̇_R − φ̇_L), φ̇_R(φ̇_L − φ̇_R)], κ [kg m²] | m_c d r³/L² = {_bias_coefficient(Fp, pp.as_vector()):.4g} | "
          f"(m_c d + m_m f_G) r³/L² = {_bias_coefficient(Fr, pr.as_vector()):.4g} |",
          f"| torque for the ellipse, Test 2 gains, matched controller | {tau_stats(runs['test2'])} | "
          f"{tau_stats(runs['test2-rigid-matched'])} |",
          "", "Tracking when the paper's lumped controller drives the rigid-body plant (model mismatch):", "",
          "| scenario | max \\|e\\| | final \\|e\\| | max \\|τ\\| |", "|---|---|---|---|"]
    for name in ("test2", "test2-rigid", "test3", "test3-rigid"):
        r = runs[name]
        md.append(f"| {name} ({r.scenario.plant_model} plant, {r.scenario.controller_model} controller) | "
                  f"{r.error_norm.max() * 1e3:.1f} mm | {r.error_norm[-1] * 1e3:.2f} mm | {np.abs(r.tau).max():.4f} N m |")
    md += ["", "![models](models.png)", ""]
    return md


def plot_models(runs: dict[str, SimResult], path: Path) -> None:
    plt = _figure()
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(12, 4.5), constrained_layout=True)
    for name, style in (("test2", "tab:blue"), ("test2-rigid", "tab:red"), ("test3", "tab:green"), ("test3-rigid", "tab:orange")):
        r = runs[name]
        ax.semilogy(r.t, np.maximum(r.error_norm, 1e-9), color=style,
                    label=f"{name}: {r.scenario.plant_model} plant, {r.scenario.controller_model} controller")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("|e| [m]")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    ax.set_title("tracking error under model mismatch")
    for name, style in (("test2", "tab:blue"), ("test2-rigid-matched", "tab:red")):
        r = runs[name]
        bx.plot(r.t, r.tau[:, 0], color=style, label=f"{r.scenario.plant_model} model: " + r"$\tau_R$")
        bx.plot(r.t, r.tau[:, 1], color=style, ls=":", label=f"{r.scenario.plant_model} model: " + r"$\tau_L$")
    bx.set_xlabel("t [s]")
    bx.set_ylabel("torque [N m]")
    bx.grid(alpha=0.3)
    bx.legend(fontsize=8)
    bx.set_title("torques for the same motion (Test 2 gains, matched controller)")

    atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=110, format=figure_format(path)))
    plt.close(fig)


#: the skid-steer runs of the report: the three controllers on the Test 2 ellipse (mu = 0.6)
SKID_RUNS = (("test2-skid", "paper"), ("test2-skid-rigid", "rigid_body"), ("test2-skid-ctrl", "skid_steer"))


def skid_section(out: Path | Callable[[str], Path], backend: str = "c") -> list[str]:
    """The robot as it is: the skid-steer plant (mu = 0.6) under each controller on Test 2."""
    runs = {ctrl: simulate(name, backend=backend) for name, ctrl in SKID_RUNS}
    fig, axes = new_figure(1, 3, figsize=(16, 4.6))
    ax, bx, cx = axes
    ref = runs["paper"].y_d
    ax.plot(ref[:, 0], ref[:, 1], color="0.6", lw=3, label="desired")
    for (ctrl, r), color in zip(runs.items(), ("tab:red", "tab:orange", "tab:blue")):
        ax.plot(r.y[:, 0], r.y[:, 1], color=color, lw=1.2, label=f"F, {ctrl} controller")
        bx.semilogy(r.t, np.maximum(r.error_norm, 1e-6), color=color, label=ctrl)
        cx.plot(r.t, r.tau[:, 0], color=color, lw=1, label=f"{ctrl}: " + r"$\tau_R$")
        cx.plot(r.t, r.tau[:, 1], color=color, lw=1, ls=":", label=f"{ctrl}: " + r"$\tau_L$")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_title(f"skid-steer plant, mu = {MU_ESTIMATE:g}: paths of F")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    bx.set_title("|e|")
    bx.set_xlabel("t [s]")
    bx.set_ylabel("|e| [m]")
    cx.set_title("torques")
    cx.set_xlabel("t [s]")
    cx.set_ylabel("torque [N m]")
    for a in axes:
        a.grid(alpha=0.3, which="both")
        a.legend(fontsize=7)
    save_figure(fig, _where(out)("skid_steer.png"))
    md = ["## The robot as it is: the skid-steer plant", "",
          f"The same ellipse (Test 2 gains) on the `skid_steer` model (wheel-ground friction, mu = {MU_ESTIMATE:g}) under the",
          f"paper's controller, the rigid-body law and the skid-steer controller (its friction estimate {MU_ESTIMATE:g}).",
          f"`a4wd1 validate` compares these with MuJoCo at mu = 0.3, {MU_ESTIMATE:g} and 1.0.", "",
          "| controller | max \\|e\\| after 3 s | final \\|e\\| | peak \\|τ\\| | max slip speed |", "|---|---|---|---|---|"]
    for ctrl, r in runs.items():
        after = r.t >= 3.0
        md.append(f"| {ctrl} | {r.error_norm[after].max() * 1e3:.1f} mm | {r.error_norm[-1] * 1e3:.2f} mm | "
                  f"{np.abs(r.tau).max():.3f} N m | {np.max(r.slip) if r.slip is not None else math.nan:.3f} m/s |")
    md += ["", "![skid steer](skid_steer.png)", ""]
    return md
