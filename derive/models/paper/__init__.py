"""The paper's model: the lumped kinetic energy (39) on the no-slip constraints (14)-(38), its
NPID (62) and torque law (57), (60), and the paper's equations as printed (``printed.py``)."""

from __future__ import annotations

from ...codegen.constrained import build_constrained
from ...core.constrained import derive_constrained
from ...core.model import Model
from ...core.symbols import PARAMS, q, qdot
from . import docs, printed
from .constraints import CONSTRAINTS, output_point
from .control import GAIN_NAMES, npid_torque_law
from .energy import lumped_kinetic_energy


def no_slip_model(**fields) -> Model:
    """A model of the platform on the paper's no-slip constraints, with F as its output and the
    paper's NPID and torque law as its controller; ``fields``: its name, parameters, energy and
    whatever else it declares."""
    return Model(derivation=derive_constrained, builder=build_constrained, constraints=CONSTRAINTS,
                 output=output_point, coordinates=tuple(q), rates=tuple(qdot), controllers=(npid_torque_law,),
                 signal_loops={"rk4_chunk_matched": "closed_loop_matched"}, **fields)


MODEL = no_slip_model(
    name="paper",
    params=PARAMS,
    kinetic_energy=lumped_kinetic_energy,
    equation="(39)",
    description="the paper's lumped kinetic energy (39), with the cross-term offset d",
    default_manifest={
        "state": ["x_G", "y_G", "phi_R", "phi_L", "dphi_R", "dphi_L"],
        "closed_loop_state": ["x_G", "y_G", "phi_R", "phi_L", "dphi_R", "dphi_L", "z1", "z2"],
        "gains": list(GAIN_NAMES),
    },
    docs=docs.pages,
    printed=printed.equations,
    dimension_errata=printed.DIMENSION_ERRATA,
)
