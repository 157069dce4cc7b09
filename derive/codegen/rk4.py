"""One classical RK4 step of a closed loop, as a generated function."""

from __future__ import annotations

import casadi as ca


def add_rk4_step(add, funcs: dict[str, ca.Function], suffix: str, inputs: tuple, nq: int, equation: str,
                 doc: str) -> None:
    """``rk4_step<suffix>``: one RK4 step of ``closed_loop<suffix>`` (:func:`rk4_sx`), with the
    controller's torque and the plant's F (its first ``nq`` states) at the step's start."""
    xi, ref3, eta3, gains, p, pc, hh = inputs
    xn, tau0 = rk4_sx(funcs[f"closed_loop{suffix}"], *inputs)
    y0 = funcs["output"](xi[:nq], p)
    add(f"rk4_step{suffix}", [("xi", xi), ("ref3", ref3), ("eta3", eta3), ("gains", gains), ("p", p), ("p_ctrl", pc), ("h", hh)],
        [("xi_next", xn, "SI"), ("tau", tau0, "N m, the controller's torque at xi"), ("y", y0, "m, the plant's F at xi")],
        equation, doc)


def rk4_sx(f_cl: ca.Function, xi: ca.SX, ref3: ca.SX, eta3: ca.SX, gains: ca.SX, p: ca.SX, pc: ca.SX,
           hh: ca.SX) -> tuple[ca.SX, ca.SX]:
    """One classical RK4 step of the closed loop ``f_cl``, its inputs at t, t + h/2, t + h; also
    the controller's torque at the step's start."""
    nr, ne = ref3.size1() // 3, eta3.size1() // 3
    stage = [(ref3[nr * k:nr * k + nr], eta3[ne * k:ne * k + ne]) for k in range(3)]
    k1, tau0 = f_cl(xi, *stage[0], gains, p, pc)
    k2 = f_cl(xi + hh / 2 * k1, *stage[1], gains, p, pc)[0]
    k3 = f_cl(xi + hh / 2 * k2, *stage[1], gains, p, pc)[0]
    k4 = f_cl(xi + hh * k3, *stage[2], gains, p, pc)[0]
    return xi + hh / 6 * (k1 + 2 * k2 + 2 * k3 + k4), tau0


__all__ = ["add_rk4_step", "rk4_sx"]
