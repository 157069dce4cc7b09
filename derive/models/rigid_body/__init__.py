"""The rigid-body model: K assembled from the platform, the four wheels and the arm mass at F, on
the paper's constraints, with the paper's controller."""

from __future__ import annotations

from ...core.symbols import PARAMS_RIGID
from ..paper import no_slip_model
from .energy import rigid_bodies, rigid_kinetic_energy  # noqa: F401 - the model's bodies

MODEL = no_slip_model(
    name="rigid_body",
    params=PARAMS_RIGID,
    kinetic_energy=rigid_kinetic_energy,
    equation="(39), assembled from the bodies",
    description="rigid bodies: platform, four wheels at (+-a, +-l) with spin and yaw inertia, arm mass at F",
)
