"""The AL5A arm at the front point F: its parameters and its generated kinematics.

The paper lumps the arm into a point mass m_m at F; this module gives the arm's geometry so that
the gripper can be placed (``load("casadi", model="al5a")``: ``arm_forward_kinematics``,
``arm_jacobian``, ``arm_inverse_kinematics``, ``arm_within_limits``, ``gripper_pose``,
``gripper_inverse_kinematics``; derived in ``derive/models/al5a/arm.py``).

The preset is a documented assumption, not a measurement: the link lengths are Lynxmotion's
catalogue figures for the AL5A as recalled here (shoulder to elbow 3.75 in, elbow to wrist
4.25 in), the shoulder height and the tool length are estimates for the arm on the A4WD1's top
plate, the joint limits are the servos' 180 degrees about their centres, and the link masses
split the paper's m_m = 0.595 kg. Measure your arm and pass your own :class:`ArmParams`.
"""

from __future__ import annotations

import math
from typing import ClassVar

import numpy as np

from . import contract
from .contract import ARM_NAMES, JOINTS  # noqa: F401 - re-exported: p_arm's order, the joints
from .errors import InputError
from .params import Params
from .paramset import ParamSet, parameters

IN = 0.0254  # m


def urdf_inertial(m: float, xyz: str, ixx: float, iyy: float, izz: float) -> str:
    """A URDF ``<inertial>``: mass ``m`` at ``xyz``, principal inertias along the link's axes."""
    return (f'<inertial><origin xyz="{xyz}" rpy="0 0 0"/><mass value="{m!r}"/>'
            f'<inertia ixx="{ixx!r}" ixy="0" ixz="0" iyy="{iyy!r}" iyz="0" izz="{izz!r}"/></inertial>')


def urdf_joint(name: str, parent: str, child: str, xyz: str, axis: str, lo: float | None = None,
               hi: float | None = None, kind: str = "revolute") -> str:
    """A URDF ``<joint>`` (``kind`` revolute with limits, or continuous / prismatic without)."""
    limit = f'<limit lower="{lo!r}" upper="{hi!r}" effort="1" velocity="10"/>' if lo is not None else ""
    if kind == "prismatic":
        limit = '<limit lower="-100" upper="100" effort="1" velocity="10"/>'
    return (f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
            f'<origin xyz="{xyz}" rpy="0 0 0"/><axis xyz="{axis}"/>{limit}</joint>')


@parameters
class ArmParams(ParamSet):
    """The AL5A's geometry (SI), joint limits (rad) and link masses (kg).

    ``h_0``: shoulder axis above the floor; ``L_1`` shoulder to elbow, ``L_2`` elbow to wrist,
    ``L_3`` wrist to the tool point; ``m_0`` the base (yaw servo and turntable, on the yaw axis),
    ``m_1``, ``m_2`` the upper arm and forearm, ``m_3`` wrist and gripper. For the inertias each
    link is a uniform bar of square section ``w_link`` with its mass centre half-way along it,
    the turntable a disc of radius ``r_base`` (assumptions).

    :meth:`as_vector` is ``p_arm`` of the generated functions (:data:`ARM_NAMES`: the geometry and
    the joint limits); ``from_vector(p_arm, m_0=..., m_1=..., m_2=..., m_3=...)`` takes the masses
    by name."""

    QUANTITIES: ClassVar[tuple[contract.Quantity, ...]] = contract.ARM
    NAMES: ClassVar[tuple[str, ...]] = ARM_NAMES
    WHAT: ClassVar[str] = "arm parameter"

    h_0: float
    L_1: float
    L_2: float
    L_3: float
    psi_min: float
    psi_max: float
    alpha_min: float
    alpha_max: float
    beta_min: float
    beta_max: float
    gamma_min: float
    gamma_max: float
    m_0: float
    m_1: float
    m_2: float
    m_3: float
    w_link: float = 0.03
    r_base: float = 0.035

    def _check(self) -> None:
        for j in JOINTS:
            lo, hi = getattr(self, f"{j}_min"), getattr(self, f"{j}_max")
            if not lo < hi:
                raise InputError(f"arm joint {j}: limits [{lo}, {hi}] need min < max")

    @property
    def mass(self) -> float:
        """The arm's total mass: the paper's m_m when the arm is lumped at F."""
        return self.m_0 + self.m_1 + self.m_2 + self.m_3

    @property
    def reach(self) -> float:
        """The farthest the wrist axis gets from the shoulder axis: L_1 + L_2."""
        return self.L_1 + self.L_2

    def inertia_vector(self) -> np.ndarray:
        """``p_inertia`` of ``arm_mass_matrix`` and ``arm_gravity``: [m_0, m_1, m_2, m_3, w_link, r_base]."""
        return np.array([self.m_0, self.m_1, self.m_2, self.m_3, self.w_link, self.r_base])

    def urdf(self) -> str:
        """The arm as a URDF (fixed base on the floor under F), from these parameters: what an
        independent rigid-body library loads to check the generated dynamics."""
        parts = ['<?xml version="1.0"?>', '<robot name="al5a">', '<link name="floor"/>',
                 *self.urdf_elements("floor", "0 0 0"), "</robot>"]
        return "\n".join(parts) + "\n"

    def urdf_elements(self, parent: str, origin: str) -> list[str]:
        """The arm's links and joints as URDF elements, its base (the yaw axis on the floor) at
        ``origin`` in the link ``parent``: for :meth:`urdf` and the whole robot's URDF."""
        r2 = self.r_base ** 2
        # pitch up is a rotation about -y of the yawed frame
        return [f'<link name="turntable">{urdf_inertial(self.m_0, "0 0 0", self.m_0 * r2 / 4, self.m_0 * r2 / 4, self.m_0 * r2 / 2)}</link>',
                f'<link name="upper_arm">{self._bar(self.m_1, self.L_1)}</link>',
                f'<link name="forearm">{self._bar(self.m_2, self.L_2)}</link>',
                f'<link name="wrist">{self._bar(self.m_3, self.L_3)}</link>',
                urdf_joint("psi", parent, "turntable", origin, "0 0 1", self.psi_min, self.psi_max),
                urdf_joint("alpha", "turntable", "upper_arm", f"0 0 {self.h_0!r}", "0 -1 0", self.alpha_min, self.alpha_max),
                urdf_joint("beta", "upper_arm", "forearm", f"{self.L_1!r} 0 0", "0 -1 0", self.beta_min, self.beta_max),
                urdf_joint("gamma", "forearm", "wrist", f"{self.L_2!r} 0 0", "0 -1 0", self.gamma_min, self.gamma_max)]

    def _bar(self, m: float, L: float) -> str:
        w2 = self.w_link ** 2
        return urdf_inertial(m, f"{L / 2!r} 0 0", m * w2 / 6, m * (L * L + w2) / 12, m * (L * L + w2) / 12)

    def limits(self) -> np.ndarray:
        """(4, 2) the joints' [min, max]."""
        return self.as_vector()[4:].reshape(4, 2)

    @classmethod
    def preset(cls, platform: Params | None = None) -> "ArmParams":
        """The documented assumption (module doc); its masses add up to the platform's m_m
        (the paper's 0.595 kg by default)."""
        m_m = (platform or Params.paper()).m_m
        split = np.array([0.34, 0.22, 0.19, 0.25])  # base, upper arm, forearm, wrist and gripper
        m = m_m * split / split.sum()
        half = math.pi / 2
        return cls(h_0=0.150, L_1=3.75 * IN, L_2=4.25 * IN, L_3=0.085,
                   psi_min=-half, psi_max=half, alpha_min=0.0, alpha_max=math.pi,
                   beta_min=-math.pi, beta_max=0.0, gamma_min=-half, gamma_max=half,
                   m_0=float(m[0]), m_1=float(m[1]), m_2=float(m[2]), m_3=float(m[3]))
