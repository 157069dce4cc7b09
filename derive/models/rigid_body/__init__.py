"""The rigid-body model: K assembled from the platform, the four wheels and the arm mass at F, on
the paper's constraints, with the paper's controller."""

from __future__ import annotations

from ...codegen.constrained import build_constrained
from ...core.constrained import derive_constrained
from ...core.model import Model
from ...core.symbols import PARAMS_RIGID, q, qdot
from ..paper.constraints import CONSTRAINTS, output_point
from ..paper.control import npid_torque_law
from .energy import rigid_bodies, rigid_kinetic_energy  # noqa: F401 - the model's bodies

MODEL = Model(
    name="rigid_body",
    params=PARAMS_RIGID,
    kinetic_energy=rigid_kinetic_energy,
    equation="(39), assembled from the bodies",
    description="rigid bodies: platform, four wheels at (+-a, +-l) with spin and yaw inertia, arm mass at F",
    derivation=derive_constrained,
    builder=build_constrained,
    constraints=CONSTRAINTS,
    output=output_point,
    coordinates=tuple(q),
    rates=tuple(qdot),
    controllers=(npid_torque_law,),
    signal_loops={"rk4_chunk_matched": "closed_loop_matched"},
)
