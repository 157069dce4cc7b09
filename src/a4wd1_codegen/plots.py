"""Figures like the paper's Figs. 4-11: the paths of F (blue) and G (magenta) over the desired
path, and the errors e1, e2 against time. Matplotlib with the Agg backend; files written atomically."""

from __future__ import annotations

import os
import sys
from typing import TYPE_CHECKING

import numpy as np

from .iohelpers import atomic_write, figure_format

if TYPE_CHECKING:
    from .simulate import SimResult


def _figure():
    import warnings

    if "matplotlib" not in sys.modules:
        # the figures are drawn off screen (Agg) whatever MPLBACKEND says, so a backend name
        # matplotlib does not know there must not stop its import
        saved = os.environ.get("MPLBACKEND")
        if saved is not None:
            os.environ["MPLBACKEND"] = "agg"
        try:
            import matplotlib  # noqa: F401
        finally:
            if saved is not None:
                os.environ["MPLBACKEND"] = saved
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    # a figure of a diverged run (huge or degenerate limits) must not print warnings at the user
    warnings.filterwarnings("ignore", module="matplotlib")
    return plt


def plot_run(res: SimResult, path: str, title: str | None = None) -> None:
    """Path of F and G over y_d (left) and e1, e2 over time (right), as one PNG."""
    plt = _figure()
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(12, 5), constrained_layout=True)
    ax.plot(res.y_d[:, 0], res.y_d[:, 1], "k--", lw=1.2, label="desired path $y_d$")
    ax.plot(res.x[:, 0], res.x[:, 1], color="magenta", lw=1.2, label="G (platform)")
    ax.plot(res.y[:, 0], res.y[:, 1], color="blue", lw=1.5, label="F (front point, arm base)")
    ax.plot(res.y[0, 0], res.y[0, 1], "o", color="blue", ms=5)
    ax.plot(res.x[0, 0], res.x[0, 1], "o", color="magenta", ms=5)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=9)
    ax.set_title("tracking in the x-y plane")
    # the zero line goes underneath, and e2 is dashed: an error that is zero stays visible
    bx.axhline(0.0, color="0.6", lw=0.6, zorder=1)
    bx.plot(res.t, res.e[:, 0], color="tab:blue", lw=1.6, zorder=3, label="$e_1 = x_F - y_{d1}$")
    bx.plot(res.t, res.e[:, 1], color="tab:red", lw=1.2, ls="--", zorder=4, label="$e_2 = y_F - y_{d2}$")
    bx.set_xlabel("t [s]")
    bx.set_ylabel("error [m]")
    bx.grid(True, alpha=0.3)
    bx.legend(loc="best", fontsize=9)
    bx.set_title("tracking errors")
    fig.suptitle(title or f"{res.scenario.name}: {res.scenario.gains.describe()}  ({res.scenario.perturbation.describe()})",
                 fontsize=11)
    atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=110, format=figure_format(path)))
    plt.close(fig)


def plot_torques(res: SimResult, path: str) -> None:
    """Wheel torques against time."""
    plt = _figure()
    fig, ax = plt.subplots(figsize=(7, 3.5), constrained_layout=True)
    ax.plot(res.t, res.tau[:, 0], label=r"$\tau_R$")
    ax.plot(res.t, res.tau[:, 1], label=r"$\tau_L$")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("torque [N m]")
    ax.grid(True, alpha=0.3)
    ax.legend()
    ax.set_title(f"{res.scenario.name}: wheel torques")
    atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=110, format=figure_format(path)))
    plt.close(fig)


def plot_montecarlo(t: np.ndarray, err: np.ndarray, final: np.ndarray, path: str, title: str) -> None:
    """Spread of |e| over time (median and envelopes) and the distribution of the final |e|."""
    plt = _figure()
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(12, 4.5), constrained_layout=True)
    q = np.quantile(err, [0.0, 0.05, 0.5, 0.95, 1.0], axis=0)
    ax.fill_between(t, q[0], q[4], color="tab:blue", alpha=0.15, label="min-max")
    ax.fill_between(t, q[1], q[3], color="tab:blue", alpha=0.35, label="5-95 %")
    ax.plot(t, q[2], color="tab:blue", lw=1.5, label="median")
    ax.set_yscale("log")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("|e| [m]")
    ax.grid(True, alpha=0.3, which="both")
    ax.legend()
    ax.set_title("tracking error over the runs")
    bx.hist(final, bins=40, color="tab:blue", alpha=0.8)
    bx.set_xlabel("final |e| [m]")
    bx.set_ylabel("runs")
    bx.grid(True, alpha=0.3)
    bx.set_title("final error")
    fig.suptitle(title, fontsize=11)
    atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=110, format=figure_format(path)))
    plt.close(fig)


def new_figure(rows: int, cols: int, figsize: tuple[float, float], squeeze: bool = True):
    """A figure and its axes on the Agg backend, constrained layout."""
    plt = _figure()
    return plt.subplots(rows, cols, figsize=figsize, constrained_layout=True, squeeze=squeeze)


def save_figure(fig, path, dpi: int = 110) -> str:
    """Write ``fig`` atomically in the format of the path's extension, then close it."""
    plt = _figure()
    path = str(path)
    atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=dpi, format=figure_format(path)))
    plt.close(fig)
    return path
