"""A model from a folder alone: the two-wheel differential drive of tests/fixtures/models/diff_drive
is registered, generated into a temporary folder, loaded by the runtime and simulated."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from derive.generate import write_all
from derive.models import MODELS, load_model_folder

FIXTURE = Path(__file__).resolve().parent.parent / "fixtures" / "models" / "diff_drive"
#: r, L, f_G, d, m_c, m_w, I_c, I_w (SI): the mass centre on the axle, so that a turn on the spot stays there
P = np.array([0.06, 0.3, 0.1, 0.0, 2.0, 0.2, 0.05, 4e-4])


@pytest.fixture(scope="module")
def generated(tmp_path_factory):
    model = load_model_folder(FIXTURE)
    out = tmp_path_factory.mktemp("diff_drive")
    write_all(out, models={model.name: model})
    return model, out


def test_the_folder_declares_a_model_the_registry_does_not_hold(generated):
    model, _ = generated
    assert model.name == "diff_drive" and "diff_drive" not in MODELS
    assert load_model_folder(FIXTURE) is model  # loaded once


def test_the_manifest_lists_its_functions(generated):
    model, out = generated
    man = json.loads((out / "manifest.json").read_text())
    assert list(man["models"]) == ["diff_drive"] and man["default_model"] == "diff_drive"
    assert man["components"] == {}
    entry = man["models"]["diff_drive"]
    assert entry["params"] == [str(s) for s in model.params]
    for name in ("kinetic_energy", "mass_matrix", "forward_dynamics", "torque_law", "constraint_forces", "npid",
                 "closed_loop", "rk4_step", "closed_loop_matched", "rk4_chunk", "rk4_chunk_matched"):
        assert name in entry["functions"], name
    assert not any("_ctrl_" in n for n in entry["functions"])  # no other model generated with it
    assert (out / "c" / "a4wd1.c").is_file() and (out / "docs" / "units.md").is_file()


def _load(out: Path):
    from a4wd1_codegen import artifacts

    return artifacts._load("casadi", "diff_drive", str(out))


def _integrate(F, tau, seconds: float = 1.0, h: float = 1e-3) -> np.ndarray:
    """Classical RK4 on the generated forward dynamics, from rest at the origin."""
    f = F["forward_dynamics"]
    x = np.zeros(6)
    for _ in range(round(seconds / h)):
        k1 = np.asarray(f(x, tau, P)).ravel()
        k2 = np.asarray(f(x + h / 2 * k1, tau, P)).ravel()
        k3 = np.asarray(f(x + h / 2 * k2, tau, P)).ravel()
        k4 = np.asarray(f(x + h * k3, tau, P)).ravel()
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x


def test_equal_torques_drive_straight(generated):
    _, out = generated
    x = _integrate(_load(out), np.array([0.01, 0.01]))
    assert x[0] > 0.01  # x_G grows
    assert abs(x[1]) < 1e-12  # y_G stays 0
    assert abs(x[2] - x[3]) < 1e-9  # no heading: theta = c (phi_R - phi_L)
    assert x[4] > 0 and abs(x[4] - x[5]) < 1e-9


def test_opposite_torques_spin_in_place(generated):
    _, out = generated
    x = _integrate(_load(out), np.array([0.01, -0.01]))
    theta = P[0] / P[1] * (x[2] - x[3])
    assert theta > 0.1  # turns left
    assert np.hypot(x[0], x[1]) < 1e-9  # G stays where it was


def test_the_generated_rk4_step_is_a_closed_loop(generated):
    """The generated closed-loop step holds the robot at rest on a reference at rest."""
    _, out = generated
    F = _load(out)
    step = F["rk4_step"]
    y0 = np.asarray(F["output"](np.zeros(4), P)).ravel()
    ref3 = np.tile(np.concatenate([y0, np.zeros(4)]), 3)
    gains = np.array([2.0, 2.0, 3.0, 3.0, 0.5, 0.5, 1.0, 1.0])
    xi = np.zeros(8)
    for _ in range(100):
        xi = np.asarray(step(xi, ref3, np.zeros(6), gains, P, P, 1e-2)[0]).ravel()
    assert np.allclose(xi, 0.0, atol=1e-12)
