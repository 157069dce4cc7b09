"""The paper model's pages of generated/docs: ``equations.md`` (every derived quantity in LaTeX)
and ``errata.md``.

Both are deterministic: fixed order, SymPy's canonical printing under the pinned version,
numbers formatted to a few significant digits.
"""

from __future__ import annotations

import sympy as sp

from a4wd1_codegen.gains import analyse

from ...codegen.banner import md_banner
from ...core import symbols as s
from ...core.dimensions import dim, show
from ...core.pipeline import derive
from ...core.simplify import nice, nice_matrix
from . import constraints as kin
from .printed import equations

_NAMES = {s.theta: sp.Symbol(r"\theta"), s.dphi_R: sp.Symbol(r"\dot\varphi_R"), s.dphi_L: sp.Symbol(r"\dot\varphi_L"),
          s.dx_G: sp.Symbol(r"\dot x_G"), s.dy_G: sp.Symbol(r"\dot y_G"), s.phi_R: sp.Symbol(r"\varphi_R"),
          s.phi_L: sp.Symbol(r"\varphi_L"), s.ddphi_R: sp.Symbol(r"\ddot\varphi_R"), s.ddphi_L: sp.Symbol(r"\ddot\varphi_L"),
          s.lam1: sp.Symbol(r"\lambda_1"), s.lam2: sp.Symbol(r"\lambda_2"), s.tau_R: sp.Symbol(r"\tau_R"),
          s.tau_L: sp.Symbol(r"\tau_L"), s.dtheta: sp.Symbol(r"\dot\theta"), s.dx_P: sp.Symbol(r"\dot x_P"),
          s.dy_P: sp.Symbol(r"\dot y_P"), s.ddx_G: sp.Symbol(r"\ddot x_G"), s.ddy_G: sp.Symbol(r"\ddot y_G")}

#: paper test gains (k_p, k_d, k_i, gamma) and claims, Section 7
PAPER_TESTS = (
    ("Test 1", (1.0, 1.0, 1.0, 1.0), "errors eliminated after 9 s (Fig. 5)"),
    ("Test 2", (6.0, 3.0, 2.0, 3.0), "error dies out after 3 s (Fig. 7)"),
    ("Test 3", (2.0, 5.0, 3.0, 2.0), "'further improvement': error eliminated after 2 s only (Fig. 9)"),
    ("Test 4", (2.0, 5.0, 3.0, 2.0), "with |eta| < 3, the perturbation attenuated within 3 s (Fig. 11)"),
)
ETA_BOUND = 3.0


def tex(expr) -> str:
    e = expr.xreplace(_NAMES) if hasattr(expr, "xreplace") else expr
    return sp.latex(e, mat_delim="[", mat_str="matrix")


def _dims(expr) -> str:
    """The SI dimension of each entry of ``expr`` (``derive/units.py``), compactly."""
    M = expr if isinstance(expr, sp.MatrixBase) else sp.Matrix([expr])
    cells = ["0" if M[i, j] == 0 else show(dim(sp.sympify(M[i, j]))) for i in range(M.rows) for j in range(M.cols)]
    if len(set(cells) - {"0"}) <= 1:
        return f"[{(set(cells) - {'0'} or {'0'}).pop()}]"
    rows = ["; ".join(cells[i * M.cols + j] for j in range(M.cols)) for i in range(M.rows)]
    return "[" + " | ".join(rows) + "] by row"


def _md_cell(text: str) -> str:
    return text.replace("|", r"\|").replace("\n", " ")


def equations_md(D, R=None) -> str:
    """The paper model's derivation ``D``; ``R``: the rigid-body model's, whose differing quantities follow."""
    items = [
        ("(11)", r"\begin{bmatrix}V_G\\ \omega\end{bmatrix}", kin.wheel_kinematics(), r"\boldsymbol\delta"),
        ("(12)", r"\dot{\mathbf q}_{G}", kin.body_kinematics(), r"\boldsymbol\delta"),
        ("(13)", r"\begin{bmatrix}\dot x_F\\ \dot y_F\\ \dot\theta\end{bmatrix}", nice_matrix(kin.front_point_kinematics()), r"\boldsymbol\delta"),
        ("(27), at G", r"\mathbf A_5", kin.constraint_matrix_5(), ""),
        ("(27), at P", r"\mathbf A_5^{(P)}", kin.constraint_matrix_5_P(), ""),
        ("(38)", r"\mathbf A", D.A, ""),
        ("(39)", "K", nice(D.K), ""),
        ("(44)", r"\mathbf M", nice_matrix(D.M), ""),
        ("(44)", r"\mathbf C", nice_matrix(D.C), ""),
        ("(44)", r"\mathbf E", D.E, ""),
        ("(44), eliminated", r"\boldsymbol\lambda", nice_matrix(D.lam), ""),
        ("(45)", r"\mathbf S", D.S, ""),
        ("(46)", r"\dot{\mathbf S}", nice_matrix(D.S_dot), ""),
        ("(48)", r"\mathbf S^T\mathbf M\mathbf S", nice_matrix(D.SMS), ""),
        ("(48)", r"\mathbf n = \mathbf S^T(\mathbf M\dot{\mathbf S}\boldsymbol\delta + \mathbf C)", nice_matrix(D.bias), ""),
        ("(50)", r"\boldsymbol\rho", nice_matrix(D.rho), ""),
        ("(51)", r"\mathbf y = \mathbf h(\mathbf q)", D.h, ""),
        ("(52)", r"\mathbf J_h", nice_matrix(D.J_h), ""),
        ("(53)", r"\Phi", nice_matrix(D.Phi), ""),
        ("(53)", r"\det\Phi", D.Phi_det, ""),
        ("(53)", r"\Phi^{-1}", nice_matrix(D.Phi_inv), ""),
        ("(54)", r"\dot\Phi", nice_matrix(D.Phi_dot), ""),
    ]
    lines = [md_banner(), "# Derived equations", "",
             "Every quantity below is derived in `derive/` from the kinetic energy (39) (with the cross-term offset d)",
             "and the constraints (14), (22), (23); numbers in brackets are the paper's equations.",
             "Coordinates q = [x_G, y_G, φ_R, φ_L], θ = c (φ_R − φ_L), c = r/L, l = L/2,",
             "m = m_c + 4 m_w + m_m, I = I_c + 4 I_w. The torque law (57), (60) is",
             "τ = n + SᵀMS Φ⁻¹ (v − Φ̇ δ), which gives ÿ = v (58).", ""]
    for number, lhs, expr, rhs in items:
        lines += [f"### {number}", "", "$$", f"{lhs} = {tex(expr)}{(' ' + rhs) if rhs else ''}", "$$", "",
                  f"Dimensions (SI): {_dims(expr)}.", ""]
    if R is None:
        return "\n".join(lines)
    lines += ["## The rigid-body model", "",
              "K assembled from the platform, the four wheels at (±a, ±l) and the arm mass at F (`derive/models/rigid_body/`);",
              "A, S, h and Φ are those above. The quantities that differ:", ""]
    for lhs, expr in (("K", nice(R.K)), (r"\mathbf M", nice_matrix(R.M)), (r"\mathbf C", nice_matrix(R.C)),
                      (r"\mathbf S^T\mathbf M\mathbf S", nice_matrix(R.SMS)), (r"\mathbf n", nice_matrix(R.bias))):
        lines += ["$$", f"{lhs} = {tex(expr)}", "$$", ""]
    return "\n".join(lines)


def claims_rows() -> list[tuple[str, str, str, str, str]]:
    rows = []
    for name, (kp, kd, ki, gam), claim in PAPER_TESTS:
        a = analyse(kp, kd, ki, gam)
        poles = ", ".join(f"{z.real:.4g}{z.imag:+.4g}j" for z in a.poles)
        poly = f"s³ + {kd:g} s² + {kp:g} s + {ki * gam:g}"
        if a.marginal:
            verdict = ("cannot hold: k_d k_p = k_i γ puts two poles on the imaginary axis (±j); the linearised error "
                       "does not decay, it oscillates")
        elif name == "Test 4":
            sine, l1 = a.worst_case_error(ETA_BOUND)
            verdict = (f"cannot hold for every |η| < {ETA_BOUND:g}: the gain from η to e peaks at {a.peak_gain:.3g} s² "
                       f"at ω = {a.peak_frequency:.3g} rad/s, so a sinusoid of amplitude just under {ETA_BOUND:g} m/s² "
                       f"there leaves an error of amplitude ≈ {sine:.3g} m that never decays; over every perturbation "
                       f"with |η| < {ETA_BOUND:g} the linearised error is bounded by {ETA_BOUND:g}·‖g‖₁ = {l1:.3g} m "
                       f"(‖g‖₁ = {a.l1_norm:.4g} s², g the impulse response from η to e), and a bang-bang η reaches it")
        elif name == "Test 3":
            verdict = (f"cannot hold in general: the slowest poles decay at {a.decay_rate:.3g} 1/s (2 % settling ≈ "
                       f"{a.settling_time_2pct:.3g} s), slower than Test 2's; the 'improvement' over Test 2 is contradicted")
        else:
            verdict = (f"plausible: stable, slowest decay {a.decay_rate:.3g} 1/s (2 % settling of the linearised "
                       f"error ≈ {a.settling_time_2pct:.3g} s); whether |e| is negligible at 3 s depends on the tolerance")
        rows.append((name, f"k_p={kp:g}, k_d={kd:g}, k_i={ki:g}, γ={gam:g}", poly, poles + f" ({a.verdict()})", claim, verdict))
    return rows


def errata_md(D) -> str:
    lines = [md_banner(), "# Errata of the paper", "",
             "Each row is proved by the named test in `tests/test_conformance.py`, which pins the exact difference",
             "between the equation as printed (our transcription of the OCR'd text) and as derived. OCR artifacts",
             "(garbled symbols) are readings, not errata; they are listed at the end.", "",
             "| equation | quantity | as printed | as derived | cause | consequence | test |",
             "|---|---|---|---|---|---|---|"]
    readings = []
    for e in equations(D):
        if e.reading:
            readings.append(f"* {e.number}: {e.reading}")
        if not e.is_erratum:
            continue
        printed = e.printed_text or f"${tex(e.printed)}$"
        derived = e.derived_text or f"${tex(e.derived)}$"
        lines.append(f"| {e.number} | {_md_cell(e.quantity)} | {_md_cell(printed)} | {_md_cell(derived)} | "
                     f"{_md_cell(e.cause)} | {_md_cell(e.consequence)} | `{e.test}` |")
    agree = [e.number for e in equations(D) if not e.is_erratum]
    lines += ["", "## Equations that agree with the derivation", "",
              "Asserted equal, exactly, by `test_printed_equations_that_agree` and the tests named in `derive/models/paper/printed.py`: "
              + ", ".join(agree) + ".", "",
              "## The simulation claims (Section 7)", "",
              "Each axis of the closed loop under the NPID (62), linearised about e = 0, has the characteristic",
              "polynomial s³ + k_d s² + k_p s + k_i γ (`test_characteristic_polynomial`); Routh–Hurwitz: stable iff",
              "k_d > 0, k_i γ > 0 and k_d k_p > k_i γ. Measured settling times: `python -m a4wd1_codegen report`.", "",
              "| test | gains | polynomial | poles | paper claims | verdict |", "|---|---|---|---|---|---|"]
    for row in claims_rows():
        lines.append("| " + " | ".join(_md_cell(c) for c in row) + " |")
    lines += ["", "## Readings of OCR-garbled symbols (not errata)", ""] + readings + [
        "* (1): `a` in q = [x_G, y_G, a] read as θ.",
        "* (24), (25), (34): coordinate vectors (definitions, nothing to check); (26) is A q̇ = 0 with A of (27).",
        "* Table 1: the parameter column is lost; the reading of its values is in `a4wd1_codegen/params.py` (`Params.paper`).",
        "* (30) carries +Aᵀλ and (44) −Aᵀλ: a sign convention for the unknown λ, not an erratum; we follow (44).", ""]
    return "\n".join(lines)


def pages(model, registry: dict) -> dict[str, str]:
    """The paper model's pages; the rigid-body model's quantities with them when it is registered."""
    rigid = registry.get("rigid_body")
    return {"equations.md": equations_md(derive(model), derive(rigid) if rigid is not None else None),
            "errata.md": errata_md(derive(model))}
