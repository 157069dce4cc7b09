"""Controllers as objects that step against any plant: the project's models, MuJoCo, a robot.

>>> ctrl = make_controller("paper")            # the paper's NPID (62) + torque law (60)
>>> ctrl.reset()
>>> tau = ctrl.step(t, x, ref)                  # x: measured skid-steer state (10), ref: [y_d; dy_d; ddy_d]

Every controller takes the state a real robot measures, in the skid-steer layout
``x = [x_G, y_G, theta, phi_R, phi_L, dx_G, dy_G, dtheta, dphi_R, dphi_L]``: the pose and its rate
(motion capture or an estimator) and the wheel angles and rates (encoders). ``step`` returns the
torques to hold until the next call and advances the controller's own state (the NPID integral)
by ``dt`` (forward Euler, as a sampled controller does).

The controllers of the constrained models (``"paper"``, ``"rigid_body"``) run the generated
``control_ctrl_<model>`` of the skid-steer model: the NPID on the measured position and velocity
of F, the torque law of eq. (60) on the measured heading and wheel rates.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .artifacts import load
from .checks import positive, real_number
from .contract import MAX_MAGNITUDE
from .errors import InputError, SimulationError
from .gains import Gains
from .native import native_function
from .paramset import ParamSet
from .registry import controller_params_class

#: controllers by name: the model whose torque law they use ("skid_steer": the controller built
#: for the skid-steer robot, derive/models/skid_steer/control.py)
CONTROLLERS = ("skid_steer", "paper", "rigid_body")
#: the controllers of the mobile manipulator (platform and arm; ``a4wd1_codegen.manipulator``):
#: its measured state is the whole body's (18), its reference has the gripper's path (13)
WHOLE_BODY_CONTROLLERS = ("mobile_manipulator",)
#: the NPID gains a controller gets by default: the paper's Test 2
DEFAULT_GAINS = Gains(k_p=6, k_i=2, k_d=3, gamma=3)
#: the measured-state layout every controller takes
STATE = ("x_G", "y_G", "theta", "phi_R", "phi_L", "dx_G", "dy_G", "dtheta", "dphi_R", "dphi_L")


def _brief(value: Any) -> str:
    """``repr(value)`` on one line, at most 60 characters."""
    text = " ".join(repr(value).split())
    return text if len(text) <= 60 else text[:57] + "..."


def _vector(name: str, value: Any, n: int) -> np.ndarray:
    """``value`` as ``n`` real finite numbers (integer or float entries: not strings, complex
    numbers or booleans), each within the range the models are checked for
    (+-:data:`~a4wd1_codegen.contract.MAX_MAGNITUDE`, SI)."""
    if type(value) is np.ndarray and value.dtype == np.float64 and value.shape == (n,):
        arr = value if value.flags.c_contiguous else np.ascontiguousarray(value)  # the sampled loops' case
    else:
        if isinstance(value, (str, bytes)) or value is None:
            raise InputError(f"{name} = {value!r}: expected {n} real numbers")
        try:
            raw = np.asarray(value)
        except (TypeError, ValueError):
            raise InputError(f"{name} = {_brief(value)}: expected {n} real numbers") from None
        if raw.dtype.kind not in "iuf":
            raise InputError(f"{name} = {_brief(value)}: expected {n} real numbers, not {raw.dtype} entries")
        if raw.shape != (n,):
            raise InputError(f"{name} has shape {raw.shape}: expected ({n},)")
        arr = np.ascontiguousarray(raw, dtype=np.float64)
    if not (-MAX_MAGNITUDE <= arr.min() and arr.max() <= MAX_MAGNITUDE):  # NaN fails both
        if not np.all(np.isfinite(arr)):
            raise InputError(f"{name} = {arr.tolist()}: must be finite")
        k = int(np.argmax(np.abs(arr) > MAX_MAGNITUDE))
        raise InputError(f"{name}[{k}] = {arr[k]:g}: outside the range +-{MAX_MAGNITUDE:g} (SI) that the "
                         "models are checked for")
    return arr


class Controller:
    """A sampled controller: ``reset()``, then ``tau = step(t, x, ref)`` once per ``dt``.

    Attributes
    ----------
    name : str
    params : Params
        The controller's model parameters (its estimate of the robot).
    gains : Gains
    dt : float
        Sample time [s]: how far each ``step`` advances the integral state.
    z : array
        The controller's state: the NPID integral (2) for ``paper`` and ``rigid_body``;
        ``[z1, z2, u_r, omega_r, i_u, i_omega, x0]`` (7) for ``skid_steer``, and those followed by
        the arm's joint reference (11) for ``mobile_manipulator``.
    """

    def __init__(self, name: str, params: Any, gains: Gains, dt: float, backend: str = "c"):
        self.name, self.params, self.gains, self.dt = name, params, gains, dt
        self._g = gains.as_vector()
        self._p = params.as_vector()
        # a model's own controller is its generated ``control``; the no-slip models' run on the
        # skid-steer plant's ``control_ctrl_<model>``
        own = name in ("skid_steer", *WHOLE_BODY_CONTROLLERS)
        model = name if name in WHOLE_BODY_CONTROLLERS else "skid_steer"
        fns = load(backend, model=model)
        fn_name = "control" if own else f"control_ctrl_{name}"
        self._fn = fns[fn_name]
        self._init = fns["control_init"] if own else None
        self.n_state = self._fn.size1_in(1)
        self.n_x, self.n_ref = self._fn.size1_in(0), self._fn.size1_in(2)
        self.z: np.ndarray | None = None
        self._native = None
        if backend == "c":
            self._native = native_function(fn_name, model)
            self._tau = np.zeros(self._fn.size1_out(0))
            self._zdot = np.zeros(self.n_state)
        self.reset()

    def reset(self) -> None:
        """Start afresh: the NPID integral at zero; the skid-steer controller's other states are
        set from the first measurement (its velocity reference at the measured velocity)."""
        self.z = None if self._init is not None else np.zeros(self.n_state)

    def evaluate(self, x: Any, ref: Any) -> tuple[np.ndarray, np.ndarray]:
        """``(tau, zdot)`` at the current integral state, without advancing it."""
        xv = _vector("x", x, self.n_x)
        rv = _vector("ref", ref, self.n_ref)
        if self.z is None:
            assert self._init is not None  # a controller without its own initial state starts at zero
            self.z = np.asarray(self._init(xv, self._p)).reshape(-1)
        if self._native is not None:
            self._native([xv, self.z, rv, self._g, self._p], [self._tau, self._zdot])
            return self._tau.copy(), self._zdot.copy()
        tau, zd = self._fn(xv, self.z, rv, self._g, self._p)
        return np.asarray(tau).reshape(-1), np.asarray(zd).reshape(-1)

    def step(self, t: float, x: Any, ref: Any) -> np.ndarray:
        """The torques ``[tau_R, tau_L]`` [N m] for the measured state ``x`` and ``ref = [y_d; dy_d; ddy_d]``
        (the mobile manipulator's: the whole-body state, the reference with the gripper's path, and
        the servos' torques after the sides'); the controller's state advances by ``dt``."""
        t = real_number(t, "t", unit="s", what="", magnitude=None)
        tau, zd = self.evaluate(x, ref)
        if not np.all(np.isfinite(tau)):
            raise SimulationError(f"controller {self.name} at t = {t:g} s: non-finite torque {tau.tolist()} "
                                  "from a finite state and reference")
        self.z = np.asarray(self.z) + self.dt * zd
        return tau

    def __repr__(self) -> str:
        return f"<Controller {self.name!r} dt={self.dt} gains={self._g.tolist()}>"


def make_controller(name: str, params: ParamSet | None = None, gains: Gains | None = None, dt: float = 1e-3,
                    backend: str = "c") -> Controller:
    """A controller by name (:data:`CONTROLLERS`, :data:`WHOLE_BODY_CONTROLLERS`), on its model's
    paper preset unless ``params`` is given."""
    if name not in CONTROLLERS + WHOLE_BODY_CONTROLLERS:
        raise InputError(f"unknown controller {name!r}: expected one of {', '.join(CONTROLLERS + WHOLE_BODY_CONTROLLERS)}")
    want = controller_params_class(name)
    params = want.paper() if params is None else params
    if type(params) is not want:
        raise InputError(f"params = {params!r}: the {name} controller needs a {want.__name__}")
    gains = DEFAULT_GAINS if gains is None else gains
    if not isinstance(gains, Gains):
        raise InputError(f"gains = {gains!r}: expected a Gains")
    dt = positive(dt, "dt")
    return Controller(name, params, gains, dt, backend)
