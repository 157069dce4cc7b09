"""The log record: :class:`RobotLog`, its columns' names and the checks of its arrays.

What :mod:`~a4wd1_codegen.logs` (the CSV form, reading and writing by suffix) and
:mod:`~a4wd1_codegen.mcap_logs` (the MCAP form) both take and give; :mod:`~a4wd1_codegen.logs`
re-exports it, where users import it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .errors import InputError

#: the skid-steer state's names (the layout of ``truth`` and ``estimate``)
STATE = ("x_G", "y_G", "theta", "phi_R", "phi_L", "dx_G", "dy_G", "dtheta", "dphi_R", "dphi_L")
#: the command columns of each input kind
INPUT_COLUMNS = {"volts": ("V_R", "V_L"), "torque": ("tau_R", "tau_L")}
#: the sensor columns, in order (after ``t`` and the command)
SENSOR_COLUMNS = ("enc_R", "enc_L", "gyro_z", "pose_x", "pose_y", "pose_theta", "pose_time")


@dataclass
class RobotLog:
    """One log (SI units, one row per sample; see the module's text).

    Attributes
    ----------
    t : (N,) float
        Sample times [s], increasing within each segment.
    u : (N, 2) float
        The command held over each sample: volts ``[V_R, V_L]`` or torques ``[tau_R, tau_L]``.
    encoder : (N, 2) int
        Encoder counts ``[R, L]`` since the log's (or its segment's) start.
    gyro : (N,) float
        The gyro's yaw rate [rad/s].
    pose : (N, 3) float
        The pose fix ``[x_G, y_G, theta]`` that arrived at the sample; NaN where none did.
    pose_time : (N,) float
        When each fix was taken [s]; NaN where none arrived.
    inputs : str
        ``"volts"`` or ``"torque"``.
    segment : (N,) int
        Segment index of each row: a new segment restarts the recording (a new initial state).
    truth, estimate : (N, 10) float or None
        The true state and the stack's estimate, where known (simulation).
    meta : dict
        Free-form facts about the run (model, encoder resolution, sensors, seed ...), strings and
        numbers only.
    """

    t: np.ndarray
    u: np.ndarray
    encoder: np.ndarray
    gyro: np.ndarray
    pose: np.ndarray
    pose_time: np.ndarray
    inputs: str = "volts"
    segment: np.ndarray | None = None
    truth: np.ndarray | None = None
    estimate: np.ndarray | None = None
    meta: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.inputs not in INPUT_COLUMNS:
            raise InputError(f"log inputs = {self.inputs!r}: expected one of {', '.join(INPUT_COLUMNS)}")
        self.t = _floats(self.t, "t", (-1,))
        n = self.t.shape[0]
        if n < 2:
            raise InputError(f"log has {n} sample(s): a log needs at least 2")
        self.u = _floats(self.u, "u", (n, 2))
        enc = np.asarray(self.encoder)
        if enc.shape != (n, 2) or not np.all(np.isfinite(enc.astype(float))) or np.any(enc != np.round(enc)):
            raise InputError(f"log encoder: expected ({n}, 2) integer counts, got shape {enc.shape}")
        self.encoder = enc.astype(np.int64)
        self.gyro = _floats(self.gyro, "gyro", (n,))
        self.pose = _floats(self.pose, "pose", (n, 3), nan_ok=True)
        self.pose_time = _floats(self.pose_time, "pose_time", (n,), nan_ok=True)
        has = np.isfinite(self.pose_time)
        if np.any(np.isfinite(self.pose).all(axis=1) != has) or np.any(np.isnan(self.pose[has])):
            raise InputError("log pose: a row has a fix exactly when it has its pose_time (all of pose_x, pose_y, "
                             "pose_theta and pose_time, or none)")
        if np.any(self.pose_time[has] > self.t[has] + 1e-9):
            k = int(np.flatnonzero(has & (self.pose_time > self.t + 1e-9))[0])
            raise InputError(f"log row {k}: pose_time = {self.pose_time[k]!r} s is after the row's t = {self.t[k]!r} s "
                             "(a fix arrives after it is taken)")
        seg = np.zeros(n, dtype=np.int64) if self.segment is None else np.asarray(self.segment)
        if seg.shape != (n,) or np.any(seg != np.round(seg)):
            raise InputError(f"log segment: expected ({n},) integers, got shape {seg.shape}")
        self.segment = seg.astype(np.int64)
        if np.any(np.diff(self.segment) < 0):
            raise InputError("log segment: segments must come in order (non-decreasing)")
        same = np.diff(self.segment) == 0
        dt = np.diff(self.t)
        if np.any(dt[same] <= 0.0):
            k = int(np.flatnonzero(same & (dt <= 0.0))[0]) + 1
            raise InputError(f"log row {k}: t = {self.t[k]!r} s does not increase (previous {self.t[k - 1]!r} s); "
                             "time must increase within a segment")
        for name in ("truth", "estimate"):
            value = getattr(self, name)
            if value is not None:
                setattr(self, name, _floats(value, name, (n, 10)))

    @property
    def n(self) -> int:
        """Number of samples."""
        return int(self.t.shape[0])

    @property
    def segments(self) -> list[slice]:
        """The rows of each segment, in order."""
        assert self.segment is not None  # set by __post_init__
        edges = np.flatnonzero(np.diff(self.segment)) + 1
        bounds = [0, *edges.tolist(), self.n]
        return [slice(a, b) for a, b in zip(bounds[:-1], bounds[1:])]

    @property
    def columns(self) -> tuple[str, ...]:
        """The CSV columns of this log."""
        cols: tuple[str, ...] = ("t", *INPUT_COLUMNS[self.inputs], *SENSOR_COLUMNS, "segment")
        if self.truth is not None:
            cols += tuple(f"true_{s}" for s in STATE)
        if self.estimate is not None:
            cols += tuple(f"est_{s}" for s in STATE)
        return cols

    def rows(self, rows: slice) -> RobotLog:
        """The log of ``rows`` only (a segment, or any slice)."""
        def pick(a: np.ndarray | None) -> np.ndarray | None:
            return None if a is None else a[rows]

        return RobotLog(self.t[rows], self.u[rows], self.encoder[rows], self.gyro[rows], self.pose[rows],
                        self.pose_time[rows], self.inputs, pick(self.segment), pick(self.truth),
                        pick(self.estimate), dict(self.meta))


def _floats(value: Any, name: str, shape: tuple[int, ...], nan_ok: bool = False) -> np.ndarray:
    try:
        a = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"log {name}: expected real numbers") from None
    if a.ndim != len(shape) or any(s not in (-1, d) for s, d in zip(shape, a.shape)):
        want = tuple("N" if s == -1 else s for s in shape)
        raise InputError(f"log {name}: shape {a.shape}, expected {want}")
    bad = np.isinf(a) if nan_ok else ~np.isfinite(a)
    if np.any(bad):
        k = int(np.flatnonzero(bad.reshape(a.shape[0], -1).any(axis=1))[0])
        raise InputError(f"log {name}: row {k} is not finite ({a[k]!r}); every value must be a finite number")
    return a
