"""The paper's Tests 1-4 and further scenarios.

The paper gives the gains of each test (Section 7) but not the ellipse's size or period, nor
its perturbation beyond the bound ``|eta| < 3``, nor Test 4's initial condition. Our choices,
realistic for an A4WD1 (top speed well under 1 m/s):

* ellipse: semi-axes 1.0 m x 0.6 m about the origin, one lap in 20 s (peak speed 0.31 m/s);
* Tests 1-3 start on the path at rest, heading along the path (the paper: "starting at the
  desired trajectory"); the velocity mismatch at t = 0 is the error the controller removes;
* Test 4 starts 0.2 m off the path in x and y and is perturbed by
  ``eta = [2.9 sin(2 pi 0.5 t), 2.9 sin(2 pi 0.3 t + 1)]`` m/s^2 (``|eta_i| < 3``).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

from .contract import MU_ESTIMATE
from .errors import InputError
from .gains import Gains
from .params import Params
from .paramset import ParamSet
from .registry import controller_params_class, params_class
from .signals import (
    Circle,
    ConstantPerturbation,
    Ellipse,
    FigureEight,
    Line,
    NoPerturbation,
    Perturbation,
    RandomPerturbation,
    SinusoidalPerturbation,
    Trajectory,
)

PAPER_ELLIPSE = Ellipse(a=1.0, b=0.6, period=20.0)


@dataclass(frozen=True)
class Claim:
    """What the paper says of a test: the error is gone (or the perturbation attenuated) after ``seconds``."""

    seconds: float
    text: str
    figures: str


@dataclass(frozen=True)
class Scenario:
    """A closed-loop run: trajectory, gains, perturbation, initial condition, models.

    ``start_offset`` [m] moves F off ``y_d(0)``; ``heading_offset`` [rad] turns the robot off the
    path's tangent. ``plant_model`` and ``controller_model`` name the models of the plant and of
    the controller's torque law ("paper" or "rigid_body"). ``plant`` defaults to the plant
    model's paper preset; ``controller`` to the plant's parameters when both models are the
    same, else to the controller model's paper preset.
    """

    name: str
    description: str
    trajectory: Trajectory
    gains: Gains
    perturbation: Perturbation = field(default_factory=NoPerturbation)
    duration: float = 20.0
    dt: float = 1e-3
    start_offset: tuple[float, float] = (0.0, 0.0)
    heading_offset: float = 0.0
    plant: Params | None = None
    controller: Params | None = None
    claim: Claim | None = None
    plant_model: str = "paper"
    controller_model: str = "paper"

    def plant_params(self) -> Params:
        return self.plant or params_class(self.plant_model).paper()

    def controller_params(self) -> ParamSet:
        """The controller's parameters: the scenario's, else the plant's when both use the same
        no-slip model, else the controller model's preset (for the skid-steer controller
        :meth:`SkidControllerParams.paper`, whose friction estimate is mu = 0.6 on any floor)."""
        if self.controller is not None:
            return self.controller
        cls = controller_params_class(self.controller_model)
        if cls is params_class(self.controller_model) and self.controller_model == self.plant_model:
            return self.plant_params()
        return cls.paper()

    def with_(self, **changes: Any) -> Scenario:
        return replace(self, **changes)


def _paper_test(n: int, gains: Gains, claim: Claim, **kw: Any) -> Scenario:
    return Scenario(
        name=f"test{n}",
        description=f"paper Test {n}: ellipse, {gains.describe()}" + (", |eta| < 3" if n == 4 else ""),
        trajectory=PAPER_ELLIPSE,
        gains=gains,
        claim=claim,
        **kw,
    )


_TEST34_GAINS = Gains(k_p=2, k_i=3, k_d=5, gamma=2)
#: the skid-steer controller's outer NPID gains (the paper's Test 2 gains)
SKID_GAINS = Gains(k_p=6, k_i=2, k_d=3, gamma=3)

SCENARIOS: dict[str, Scenario] = {
    s.name: s
    for s in (
        _paper_test(1, Gains(k_p=1, k_i=1, k_d=1, gamma=1),
                    Claim(9.0, "the errors are eliminated after 9 s", "Figs. 4-5")),
        _paper_test(2, Gains(k_p=6, k_i=2, k_d=3, gamma=3),
                    Claim(3.0, "the error dies out after 3 s", "Figs. 6-7")),
        _paper_test(3, _TEST34_GAINS, Claim(2.0, "the error is eliminated after 2 s only", "Figs. 8-9")),
        _paper_test(4, _TEST34_GAINS,
                    Claim(3.0, "the perturbation's effect is attenuated within 3 s", "Figs. 10-11"),
                    perturbation=SinusoidalPerturbation(amplitude=(2.9, 2.9), frequency=(0.5, 0.3), phase=(0.0, 1.0)),
                    start_offset=(0.2, 0.2)),
        Scenario("test4-random", "Test 4 with a seeded random perturbation, |eta_i| <= 2.9 m/s^2",
                 PAPER_ELLIPSE, _TEST34_GAINS, RandomPerturbation(bound=2.9, hold=0.5, seed=4),
                 start_offset=(0.2, 0.2)),
        Scenario("test4-constant", "Test 4 with a constant perturbation eta = [2.9, -2.9] m/s^2 (the integral removes it)",
                 PAPER_ELLIPSE, _TEST34_GAINS, ConstantPerturbation((2.9, -2.9)), start_offset=(0.2, 0.2)),
        Scenario("circle", "circle of radius 0.8 m in 20 s, Test 2 gains",
                 Circle(radius=0.8, period=20.0), Gains(k_p=6, k_i=2, k_d=3, gamma=3), start_offset=(0.1, -0.1)),
        Scenario("figure8", "figure-eight 2 m x 0.8 m in 30 s, Test 2 gains",
                 FigureEight(a=1.0, b=0.8, period=30.0), Gains(k_p=6, k_i=2, k_d=3, gamma=3), duration=30.0),
        Scenario("line", "straight line at 0.2 m/s, starting 0.15 m off it, Test 2 gains",
                 Line(start=(0.0, 0.0), velocity=(0.2, 0.0)), Gains(k_p=6, k_i=2, k_d=3, gamma=3),
                 start_offset=(0.0, 0.15), duration=15.0),
        Scenario("mismatch", "Test 3 with the controller's model 20% off the plant's masses and inertias",
                 PAPER_ELLIPSE, _TEST34_GAINS,
                 controller=Params.paper().replace(
                     m_c=0.8 * 0.575, m_w=0.8 * 0.332, m_m=0.8 * 0.595,
                     I_c=0.8 * 4.15e-4, I_w=0.8 * 6.609e-4)),
        Scenario("test2-rigid", "Test 2 on the rigid-body plant, the controller on the paper's lumped model (39)",
                 PAPER_ELLIPSE, Gains(k_p=6, k_i=2, k_d=3, gamma=3), plant_model="rigid_body", controller_model="paper"),
        Scenario("test3-rigid", "Test 3 on the rigid-body plant, the controller on the paper's lumped model (39)",
                 PAPER_ELLIPSE, _TEST34_GAINS, plant_model="rigid_body", controller_model="paper"),
        Scenario("test2-rigid-matched", "Test 2 on the rigid-body plant with a rigid-body controller",
                 PAPER_ELLIPSE, Gains(k_p=6, k_i=2, k_d=3, gamma=3), plant_model="rigid_body", controller_model="rigid_body"),
        Scenario("test2-skid", f"Test 2 on the skid-steer plant (friction, mu = {MU_ESTIMATE:g}), the paper's controller",
                 PAPER_ELLIPSE, Gains(k_p=6, k_i=2, k_d=3, gamma=3), plant_model="skid_steer", controller_model="paper"),
        Scenario("test2-skid-rigid", "Test 2 on the skid-steer plant, the rigid-body model's controller",
                 PAPER_ELLIPSE, Gains(k_p=6, k_i=2, k_d=3, gamma=3), plant_model="skid_steer", controller_model="rigid_body"),
        Scenario("figure8-skid", "figure-eight on the skid-steer plant, the paper's controller",
                 FigureEight(a=1.0, b=0.8, period=30.0), Gains(k_p=6, k_i=2, k_d=3, gamma=3), duration=30.0,
                 plant_model="skid_steer", controller_model="paper"),
        Scenario("test2-skid-ctrl", f"Test 2 on the skid-steer plant (mu = {MU_ESTIMATE:g}) with the skid-steer controller",
                 PAPER_ELLIPSE, SKID_GAINS, plant_model="skid_steer", controller_model="skid_steer"),
        Scenario("figure8-skid-ctrl", "figure-eight on the skid-steer plant with the skid-steer controller",
                 FigureEight(a=1.0, b=0.8, period=30.0), SKID_GAINS, duration=30.0,
                 plant_model="skid_steer", controller_model="skid_steer"),
    )
}

PAPER_TESTS = ("test1", "test2", "test3", "test4")


def get_scenario(name: str | Scenario) -> Scenario:
    """A scenario by name (or the scenario itself)."""
    if isinstance(name, Scenario):
        return name
    try:
        return SCENARIOS[name]
    except (KeyError, TypeError):
        raise InputError(f"unknown scenario {name!r}: expected one of {', '.join(SCENARIOS)}") from None
