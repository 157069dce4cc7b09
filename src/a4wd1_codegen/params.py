"""Robot parameters: the platform models' parameter classes, validation and the paper preset.

The names, their order and units are the contract's (:mod:`a4wd1_codegen.contract`, ``DESIGN.md``):
every generated function takes ``p`` in exactly the order of :data:`PARAM_NAMES` (the paper's
model), :data:`RIGID_PARAM_NAMES` or :data:`SKID_PARAM_NAMES`, in SI units.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any, ClassVar

from . import contract
from .checks import friction
from .contract import (  # noqa: F401 - the contract's names, re-exported where callers find them
    CONTROLLER_UNITS,
    MAX_MAGNITUDE,
    MIN_MAGNITUDE,
    MU_ESTIMATE,
    PARAM_NAMES,
    PARAM_UNITS,
    RIGID_PARAM_NAMES,
    SKID_CONTROLLER_EXTRA,
    SKID_PARAM_NAMES,
)
from .errors import InputError
from .iohelpers import read_input, show
from .paramset import ParamSet, parameters

#: standard gravity [m/s^2] (the skid-steer model's normal loads)
G0 = contract.G

#: the steepest floor the skid-steer models take [rad] (``slope`` below it)
SLOPE_MAX = math.pi / 4

CM = 1e-2  # m per cm
#: the parameters the robot's yaw inertia about G is made of (:func:`yaw_inertia`)
YAW_INERTIA_NAMES = ("I_c", "m_w", "a", "L", "I_wz", "m_m", "f_G")


def yaw_inertia(I_c: float, m_w: float, a: float, L: float, I_wz: float, m_m: float, f_G: float) -> float:
    """The robot's yaw inertia about G [kg m^2]: the chassis's own, the four wheels' about G
    (their masses at (+-a, +-L/2) and their spin-free yaw inertia) and the arm's mass at F."""
    return I_c + 4 * m_w * (a**2 + (L / 2) ** 2) + 4 * I_wz + m_m * f_G**2
KG_CM2 = 1e-4  # kg*m^2 per kg*cm^2


@parameters
class Params(ParamSet):
    """Physical parameters of the A4WD1 platform with its arm (SI units).

    Attributes
    ----------
    r : float
        Wheel radius [m].
    L : float
        Distance between the left and right wheels [m]; ``l = L/2``.
    f_G : float
        Distance from G ahead to the front point F, the arm base and controlled output [m].
        ``f_G = 0`` makes the decoupling matrix singular (``det Phi = -r^2 f_G / L``).
    d : float
        Offset of the platform's mass centre ahead of G [m] (negative: behind G, common on real
        robots; bounded by I_c >= m_c d^2 and, on the skid-steer model, the axles): the coefficient of the cross
        term of K (eq. 39 as printed omits it).
    m_c : float
        Platform mass without wheels and motor rotors [kg].
    m_w : float
        Mass of each wheel plus its motor rotor [kg].
    m_m : float
        Manipulator mass, lumped at F [kg].
    I_c : float
        Platform yaw inertia about G [kg m^2].
    I_w : float
        Spin inertia of each wheel plus rotor about its axle [kg m^2].
    """

    QUANTITIES: ClassVar[tuple[contract.Quantity, ...]] = contract.PAPER
    NAMES: ClassVar[tuple[str, ...]] = PARAM_NAMES
    MODEL: ClassVar[str] = "paper"
    #: number of generalized coordinates of the model (state: q and its rates)
    N_Q: ClassVar[int] = 4
    #: the model keeps the paper's no-slip constraints (state [q; delta], 6)
    CONSTRAINED: ClassVar[bool] = True

    r: float
    L: float
    f_G: float
    d: float
    m_c: float
    m_w: float
    m_m: float
    I_c: float
    I_w: float

    def _check(self) -> None:
        if self.f_G == 0.0:
            raise InputError(
                "parameter f_G = 0.0: makes the decoupling matrix Phi singular "
                "(det Phi = -r^2 f_G / L); choose f_G != 0"
            )
        self._validate_model()
        # M(q) is positive definite iff this margin is positive (tests/derive/test_symbolic.py
        # proves it); the parallel-axis theorem (I_c >= m_c d^2) guarantees it for a real body.
        if not math.isfinite(self.mass_matrix_margin):  # pragma: no cover - the range check prevents it
            raise InputError("parameters overflow the mass-matrix check; use SI values of a real robot")
        if self.mass_matrix_margin <= 0.0:
            yaw, spin, cross = self._lumped()
            raise InputError(
                f"parameters give an indefinite mass matrix: yaw inertia + spin/(2 c^2) = "
                f"{yaw + spin / (2 * self.c**2):.6g} must exceed (cross term)^2 / m = "
                f"{cross**2 / self.m:.6g} [kg m^2] (lower d or raise I_c)"
            )

    def _validate_model(self) -> None:
        """Rules of the model beyond the contract's (none for the paper's lumped model)."""

    def _lumped(self) -> tuple[float, float, float]:
        """(yaw inertia about G, spin inertia per side, cross-term coefficient) of K."""
        return self.I, self.I_w, self.m_c * self.d

    # --- derived quantities (paper, after eq. 39) -------------------------------------------
    @property
    def m(self) -> float:
        """Total mass ``m = m_c + 4 m_w + m_m`` [kg]."""
        return self.m_c + 4.0 * self.m_w + self.m_m

    @property
    def I(self) -> float:  # noqa: E743 - the paper's name
        """Total yaw inertia ``I = I_c + 4 I_w`` [kg m^2] (the paper's lumping)."""
        return self.I_c + 4.0 * self.I_w

    @property
    def n_state(self) -> int:
        """Size of the model's state: 6 ([q; delta]) on the constraints, 10 ([q; qdot]) without."""
        return self.N_Q + 2 if self.CONSTRAINED else 2 * self.N_Q

    @property
    def c(self) -> float:
        """``c = r / L = r / (2 l)`` [-]: heading per wheel-angle difference, eq. (33)."""
        return self.r / self.L

    @property
    def mass_matrix_margin(self) -> float:
        """``I + I_w/(2c^2) - m_c^2 d^2/m`` [kg m^2] (lumped model): M(q) is positive definite iff > 0."""
        yaw, spin, cross = self._lumped()
        return yaw + spin / (2.0 * self.c**2) - cross**2 / self.m

    @classmethod
    def paper(cls) -> Params:
        """The paper's Table 1, converted to SI here and nowhere else.

        The OCR lost the parameter column of Table 1; the values and units survive in order:
        34, 6 (cm); 0.575, 0.332, 0.595 (kg); 4.15, 6.609 (kg cm^2). Reading (see README):

        * ``L = 34 cm``, ``r = 6 cm``: a 34 cm wheel radius is impossible on the A4WD1, whose
          4.75-inch wheels have r ~ 6 cm and whose overall width is about 34 cm.
        * ``m_c = 0.575, m_w = 0.332, m_m = 0.595 kg``: the order in which the text defines
          the platform, wheel and manipulator masses.
        * ``I_c = 4.15, I_w = 6.609 kg cm^2``: the order of the text's "except I_c and I_w";
          a 0.332 kg disc of radius 6 cm has 1/2 m r^2 = 5.98 kg cm^2, close to 6.609
          (wheel plus rotor), which supports I_w = 6.609.
        * ``f_G = 0.12 m``, ``d = 0.02 m``: not given in the paper; assumptions. The arm base
          sits near the front of a ~30 cm long chassis (f_G ~ 12 cm ahead of the centre);
          the platform's mass centre is a little ahead of G. With d = 0.02 m the
          parallel-axis condition I_c >= m_c d^2 (4.15e-4 >= 2.3e-4 kg m^2) holds.
        """
        return cls(
            r=6 * CM,
            L=34 * CM,
            f_G=0.12,
            d=0.02,
            m_c=0.575,
            m_w=0.332,
            m_m=0.595,
            I_c=4.15 * KG_CM2,
            I_w=6.609 * KG_CM2,
        )


@parameters
class RigidBodyParams(Params):
    """Parameters of the rigid-body model: the contract's nine, plus

    Attributes
    ----------
    a : float
        Half wheelbase: the wheels sit at (+-a, +-L/2) from G in the body frame [m].
    I_wz : float
        Yaw inertia of each wheel about its vertical diameter [kg m^2].

    Here ``I_c`` is the platform's yaw inertia about G (so ``I_c - m_c d^2`` about its own mass
    centre, which must not be negative) and ``I_w`` the spin inertia of each of the four wheels.
    """

    QUANTITIES: ClassVar[tuple[contract.Quantity, ...]] = contract.RIGID_BODY
    NAMES: ClassVar[tuple[str, ...]] = RIGID_PARAM_NAMES
    MODEL: ClassVar[str] = "rigid_body"

    a: float
    I_wz: float

    def _validate_model(self) -> None:
        if self.I_c < self.m_c * self.d**2:
            raise InputError(
                f"parameter I_c = {self.I_c:.6g}: the platform's inertia about G must be >= m_c d^2 = "
                f"{self.m_c * self.d**2:.6g} kg m^2 (parallel-axis theorem)"
            )

    @property
    def yaw_inertia(self) -> float:
        """Yaw inertia about G of the whole robot [kg m^2]: I_c + 4 m_w (a^2 + l^2) + 4 I_wz + m_m f_G^2."""
        return yaw_inertia(**{n: getattr(self, n) for n in YAW_INERTIA_NAMES})

    def _lumped(self) -> tuple[float, float, float]:
        return self.yaw_inertia, 2 * self.I_w, self.m_c * self.d + self.m_m * self.f_G

    @classmethod
    def paper(cls) -> RigidBodyParams:
        """The paper preset, plus the two bodies' dimensions the paper does not give (assumptions):
        a = 0.095 m (a 19 cm wheelbase), and the yaw inertia of a 0.332 kg wheel of radius 6 cm
        and width 6 cm as a solid cylinder, m (3 r^2 + w^2)/12 = 3.98e-4 kg m^2."""
        base = Params.paper()
        w = 0.06
        return cls(**base.as_dict(), a=0.095, I_wz=base.m_w * (3 * base.r**2 + w**2) / 12)


@parameters
class SkidSteerParams(RigidBodyParams):
    """Parameters of the skid-steer model: the rigid-body model's eleven, plus

    Attributes
    ----------
    mu : float
        Coulomb friction coefficient, wheel on floor [-] (``contract.MU_ESTIMATE`` = 0.6 by default:
        rubber on a sealed concrete or wooden floor; 0.3 a polished floor, 1.0 a rough one).
    v_s : float
        Slip-speed scale of the regularized Coulomb law F = -mu N s / sqrt(|s|^2 + v_s^2)
        [m/s]. Below breakaway the wheels creep at slip speeds of order v_s; smaller is
        closer to dry friction and stiffer to integrate.
    h_c : float
        Height above the floor of the platform's mass centre and of the arm's lumped mass [m]
        (the wheels' centres are at r): with the wheels' spin it sets how the normal loads shift
        between the axles and the sides as the robot accelerates and turns (:attr:`mass_centre_height`).
    c_rr : float
        Rolling-resistance coefficient [-]: each wheel's rolling is resisted by a moment c_rr r N
        about its axle, N the wheel's load (the force to roll it, per unit load). 0 in the preset,
        as in the paper; rubber on a hard indoor floor is about 0.01-0.02. It sets the torque and
        power of a straight run and can be identified from a log (``a4.identify(..., free=["c_rr"])``).
    slope, slope_dir : float
        The floor, an inclined plane [rad]: its inclination to the horizontal (0, level, in the
        preset; below pi/4) and the direction in the world frame in which it rises (from the x
        axis). The world frame lies in the floor; gravity's g cos(slope) loads the wheels and its
        g sin(slope) pulls every mass downhill.
    """

    QUANTITIES: ClassVar[tuple[contract.Quantity, ...]] = contract.SKID_STEER
    NAMES: ClassVar[tuple[str, ...]] = SKID_PARAM_NAMES
    MODEL: ClassVar[str] = "skid_steer"
    N_Q: ClassVar[int] = 5
    CONSTRAINED: ClassVar[bool] = False

    mu: float
    v_s: float
    h_c: float
    c_rr: float
    slope: float
    slope_dir: float

    def _validate_model(self) -> None:
        super()._validate_model()
        friction(self.mu)
        if not self.slope < SLOPE_MAX:
            raise InputError(f"slope = {self.slope!r} rad: must be < pi/4 = {SLOPE_MAX:.6g} rad (45 degrees), the "
                             "steepest floor the model is checked for")
        xc = self.mass_centre_offset
        if not abs(xc) < self.a:
            raise InputError(
                f"parameters put the mass centre {xc:.4g} m ahead of G, beyond the axles at +-a = "
                f"+-{self.a:.4g} m: a wheel pair would carry a negative load (lower f_G or m_m, or raise a)"
            )

    @property
    def mass_centre_offset(self) -> float:
        """x of the whole robot's mass centre ahead of G [m]: (m_c d + m_m f_G) / m."""
        return (self.m_c * self.d + self.m_m * self.f_G) / self.m

    @property
    def mass_centre_height(self) -> float:
        """Height of the whole robot's mass centre above the floor [m]: ((m_c + m_m) h_c + 4 m_w r) / m."""
        return ((self.m_c + self.m_m) * self.h_c + 4 * self.m_w * self.r) / self.m

    @property
    def normal_loads(self) -> tuple[float, float]:
        """Static normal load on each front and each rear wheel [N], on the floor's slope (gravity's
        g cos(slope) into it)."""
        mom = self.m_c * self.d + self.m_m * self.f_G
        g_n = G0 * math.cos(self.slope)
        return g_n * (self.m * self.a + mom) / (4 * self.a), g_n * (self.m * self.a - mom) / (4 * self.a)

    @classmethod
    def paper(cls) -> SkidSteerParams:
        """The rigid-body preset plus mu = ``contract.MU_ESTIMATE`` (rubber on a typical indoor floor), v_s = 0.003 m/s
        (assumptions; tests/models/skid_steer/test_skid_steer.py shows the results converge as v_s shrinks) and
        h_c = r (the platform's and the arm's mass at the axles' height: an assumption), c_rr = 0 (no rolling
        resistance) and a level floor (slope = slope_dir = 0), as in the paper."""
        rigid = RigidBodyParams.paper()
        return cls(**rigid.as_dict(), mu=MU_ESTIMATE, v_s=0.003, h_c=rigid.r, c_rr=0.0, slope=0.0, slope_dir=0.0)


def skid_steer_params(params: Any, who: str) -> SkidSteerParams:
    """``params`` where it is :class:`SkidSteerParams`; otherwise an :class:`InputError` saying
    that ``who`` (a plant, a study, a law's figure) needs them."""
    if not isinstance(params, SkidSteerParams):
        raise InputError(f"params = {type(params).__name__} object: {who} needs SkidSteerParams")
    return params


@parameters
class SkidControllerParams(ParamSet):
    """What the skid-steer controller knows and may do: its model of the robot and the limits.

    Attributes
    ----------
    model : SkidSteerParams
        The controller's estimate of the robot (``mu`` is an estimate: ``contract.MU_ESTIMATE`` by
        default, whatever the floor's is).
    tau_max : float
        Bound on each side's torque [N m]. Assumed for the A4WD1's two 12 V gear motors per side
        (about 0.75 N m stall torque each at the wheel, 200 rpm no-load): 0.8 N m per side, about
        half of the side's stall torque, which the motors sustain without overheating.
    dphi_max : float
        Bound on the wheel rates [rad/s]: 20 rad/s (190 rpm, 1.2 m/s), under the 200 rpm no-load speed.
    k_u, k_omega, ki_u, ki_omega : float
        Proportional [1/s] and integral [1/s^2] gains of the inner body-velocity loop (forward
        speed and yaw rate), as accelerations per velocity error.
    k_x0 : float
        Adaptation rate of the point of zero lateral velocity [1/s] (0 keeps the model's).
    """

    QUANTITIES: ClassVar[tuple[contract.Quantity, ...]] = contract.SKID_CONTROLLER
    PARTS: ClassVar[Mapping[str, type]] = {"model": SkidSteerParams}
    NAMES: ClassVar[tuple[str, ...]] = contract.names(contract.CONTROLLERS["skid_steer"])
    WHAT: ClassVar[str] = "controller parameter"
    MODEL: ClassVar[str] = "skid_steer"

    model: SkidSteerParams
    tau_max: float = 0.8
    dphi_max: float = 20.0
    k_u: float = 20.0
    k_omega: float = 20.0
    ki_u: float = 60.0
    ki_omega: float = 60.0
    k_x0: float = 2.0

    def _check(self) -> None:
        if self.model.f_G - self.model.mass_centre_offset <= 0.02:
            raise InputError(f"f_G = {self.model.f_G} m: F must sit at least 2 cm ahead of the mass centre "
                             f"({self.model.mass_centre_offset:.4g} m), where a skid-steer robot turns about")

    @classmethod
    def paper(cls) -> SkidControllerParams:
        """The recommended controller: the skid-steer preset as its model (its mu the estimate
        ``contract.MU_ESTIMATE``), the limits above."""
        return cls(SkidSteerParams.paper())


#: the largest parameter file read [bytes]
PARAMS_FILE_LIMIT = 1_000_000
#: how many names a message lists before it says how many more there are
LISTED_NAMES = 8


def listed(names: list[str] | tuple[str, ...], limit: int = LISTED_NAMES) -> str:
    """``names`` joined for a message: the first ``limit`` and how many more."""
    shown = [n if len(n) <= 40 else n[:37] + "..." for n in map(str, names[:limit])]
    more = len(names) - limit
    return ", ".join(shown) + (f" and {more} more" if more > 0 else "")


def params_from_mapping(table: Mapping[str, Any], base: Any = None, where: str = "[robot]") -> Any:
    """Override ``base`` (default: the paper preset) with the entries of ``table``."""
    base = Params.paper() if base is None else base
    unknown = sorted(set(table) - set(base.NAMES))
    if unknown:
        raise InputError(
            f"{where}: unknown parameter name(s) {listed(unknown)}; "
            f"expected any of {', '.join(base.NAMES)}"
        )
    return base.replace(**dict(table))


def load_params(path: str | Path, base: Any = None) -> Any:
    """Read a TOML file whose ``[robot]`` table overrides the paper preset (SI units).

    The file goes through :func:`~a4wd1_codegen.iohelpers.read_input`: a regular file of at most
    :data:`PARAMS_FILE_LIMIT` bytes, refused otherwise before it is read."""
    raw = read_input(path, PARAMS_FILE_LIMIT, "parameter file")
    name = show(path)
    try:
        text = raw.decode("utf-8-sig")  # a byte-order mark is tolerated
    except UnicodeDecodeError as exc:
        raise InputError(f"parameter file {name} is not UTF-8 text (byte {exc.start})") from None
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"parameter file {name} is not valid TOML: {exc}") from None
    except RecursionError:
        raise InputError(f"parameter file {name} nests arrays or tables too deeply to be a parameter file") from None
    extra = sorted(set(doc) - {"robot"})
    if extra:
        raise InputError(f"parameter file {name}: unknown table(s) {listed(extra)}; expected [robot]")
    robot = doc.get("robot")
    if not isinstance(robot, dict):
        raise InputError(f"parameter file {name}: needs a [robot] table")
    return params_from_mapping(robot, base, where=f"parameter file {name}: [robot]")
