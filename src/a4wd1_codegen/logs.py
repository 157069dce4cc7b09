"""A robot's log: what its board commanded and what its sensors read, sample by sample.

:class:`RobotLog` is what :func:`~a4wd1_codegen.identify.identify` fits and what the stack's runs
record. One row per control sample ``t_k``:

* the command held from ``t_k`` to ``t_{k+1}``: ``[V_R, V_L]`` volts at the driver (``inputs =
  "volts"``) or ``[tau_R, tau_L]`` side torques (``inputs = "torque"``);
* the sensors read at ``t_k`` (:class:`~a4wd1_codegen.sensors.SensorSpec`'s ``meas``): the
  encoder counts per side since the log's start, the gyro's yaw rate, and the pose fix that
  arrived at ``t_k`` (NaN where none did) with the time it was taken;
* optionally what a simulation knows and a robot does not: the true state and the stack's
  estimate (both in the skid-steer layout ``[q; qdot]``, 10).

The CSV form (:func:`write_csv`, :func:`read_csv`) has the columns of ``DESIGN.md``:
``t, V_R, V_L`` (or ``tau_R, tau_L``), ``enc_R, enc_L, gyro_z, pose_x, pose_y, pose_theta,
pose_time`` (the last four empty where no fix arrived), then ``segment`` (an integer: rows of one
segment are one continuous recording) and the optional ``true_*`` and ``est_*`` state columns.
Every real is written exactly (its shortest repr).

The MCAP form (:func:`write_mcap`, :func:`read_mcap`; :mod:`~a4wd1_codegen.mcap_logs`) holds the
same rows exactly, beside ROS 2 messages for robotics tools. :func:`read_log` and :func:`write_log`
choose the form by the file's suffix.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from . import mcap_logs
from .errors import InputError
from .iohelpers import atomic_write_text, read_input, show
from .mcap_logs import Joints, Tracking
from .robot_log import INPUT_COLUMNS, SENSOR_COLUMNS, STATE, RobotLog, _floats  # noqa: F401 - re-exported

#: the largest log file read [bytes]
LOG_FILE_LIMIT = 2_000_000_000


def from_samples(t: Sequence[float] | np.ndarray, meas: Sequence[Mapping[str, Any]], u: Any, inputs: str = "volts",
                 truth: Any = None, estimate: Any = None, meta: Mapping[str, Any] | None = None) -> RobotLog:
    """A log from a loop's samples: ``meas`` the :class:`~a4wd1_codegen.sensors.SensorSpec`
    readings (``"encoder"``, ``"gyro"``, ``"pose"``, ``"pose_time"``) at each ``t``, ``u`` the
    command applied after each reading."""
    n = len(t)
    pose = np.full((n, 3), np.nan)
    pose_time = np.full(n, np.nan)
    for k, m in enumerate(meas):
        if m.get("pose") is not None:
            pose[k] = m["pose"]
            pose_time[k] = m["pose_time"]
    return RobotLog(np.asarray(t, float), np.asarray(u, float), np.array([m["encoder"] for m in meas]),
                    np.array([m["gyro"] for m in meas], float), pose, pose_time, inputs, None, truth, estimate,
                    dict(meta or {}))


#: the encoder resolution of the logs made from simulated states (the preset sensors')
IDEAL_CPR = 12_000.0


def from_states(t: Any, x: Any, u: Any, inputs: str = "torque", encoder_cpr: float = IDEAL_CPR,
                meta: Mapping[str, Any] | None = None, estimate: Any = None) -> RobotLog:
    """The log of a simulated run from its true states ``x`` (N, 10, :data:`STATE`) with ideal
    sensors: the encoders ``floor((phi - phi_0) * encoder_cpr / (2 pi))`` of the true wheel angles
    (the :mod:`~a4wd1_codegen.sensors` counter without noise), the gyro the true yaw rate, no pose
    fixes; ``u`` the command of each sample, ``x`` the truth. The meta records ``encoder_cpr``
    and ``sensors = "ideal"``."""
    x = _floats(x, "truth", (-1, 10))
    counts = np.floor((x[:, 3:5] - x[0, 3:5]) * float(encoder_cpr) / (2.0 * math.pi)).astype(np.int64)
    n = x.shape[0]
    info = {"sensors": "ideal", "encoder_cpr": float(encoder_cpr), **dict(meta or {})}
    return RobotLog(np.asarray(t, float), u, counts, x[:, 7].copy(), np.full((n, 3), np.nan), np.full(n, np.nan),
                    inputs, None, x, estimate, info)


def to_csv_text(log: RobotLog) -> str:
    """The log as CSV text (the module's columns)."""
    assert log.segment is not None  # set by __post_init__
    out = io.StringIO()
    out.write(",".join(log.columns) + "\n")
    for k in range(log.n):
        fix = bool(np.isfinite(log.pose_time[k]))
        row = [repr(float(log.t[k])), *(repr(float(v)) for v in log.u[k]), str(int(log.encoder[k, 0])),
               str(int(log.encoder[k, 1])), repr(float(log.gyro[k]))]
        row += [repr(float(v)) for v in (*log.pose[k], log.pose_time[k])] if fix else ["", "", "", ""]
        row.append(str(int(log.segment[k])))
        for extra in (log.truth, log.estimate):
            if extra is not None:
                row += [repr(float(v)) for v in extra[k]]
        out.write(",".join(row) + "\n")
    return out.getvalue()


def write_csv(log: RobotLog, path: str | Path) -> Path:
    """Write ``log`` as CSV at ``path`` (atomically; see :mod:`~a4wd1_codegen.iohelpers`)."""
    atomic_write_text(path, to_csv_text(log))
    return Path(path)


def read_csv(path: str | Path) -> RobotLog:
    """Read a log written by :func:`write_csv`, or by any tool that writes the same columns."""
    raw = read_input(path, LOG_FILE_LIMIT, "log file")
    name = show(path)
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise InputError(f"log file {name} is not UTF-8 text (byte {exc.start})") from None
    reader = csv.reader(io.StringIO(text))
    header = next(reader, None)
    if not header:
        raise InputError(f"log file {name} is empty: expected a header row with t, V_R, V_L, enc_R, ...")
    header = [h.strip() for h in header]
    kinds = [k for k, cols in INPUT_COLUMNS.items() if set(cols) <= set(header)]
    if len(kinds) != 1:
        raise InputError(f"log file {name}: needs the columns V_R, V_L (volts) or tau_R, tau_L (torques), "
                         f"exactly one pair; has {', '.join(header)}")
    need = ("t", *INPUT_COLUMNS[kinds[0]], *SENSOR_COLUMNS)
    missing = [c for c in need if c not in header]
    if missing:
        raise InputError(f"log file {name}: missing column(s) {', '.join(missing)}")
    index = {c: i for i, c in enumerate(header)}
    data: dict[str, list[float]] = {c: [] for c in header}
    for line, row in enumerate(reader, start=2):
        if not row:
            continue
        if len(row) != len(header):
            raise InputError(f"log file {name} line {line}: {len(row)} fields, the header has {len(header)}")
        for c, i in index.items():
            cell = row[i].strip()
            try:
                data[c].append(math.nan if cell == "" else float(cell))
            except ValueError:
                raise InputError(f"log file {name} line {line}, column {c}: {cell[:40]!r} is not a number") from None
    col = {c: np.asarray(v, dtype=np.float64) for c, v in data.items()}

    def block(names: Sequence[str]) -> np.ndarray | None:
        return np.column_stack([col[c] for c in names]) if all(c in col for c in names) else None

    def required(names: Sequence[str]) -> np.ndarray:
        return np.column_stack([col[c] for c in names])

    for c in ("t", *INPUT_COLUMNS[kinds[0]], "enc_R", "enc_L", "gyro_z"):
        if np.any(np.isnan(col[c])):
            k = int(np.flatnonzero(np.isnan(col[c]))[0])
            raise InputError(f"log file {name} line {k + 2}, column {c}: empty (only the pose columns may be)")
    seg = col.get("segment")
    return RobotLog(col["t"], required(INPUT_COLUMNS[kinds[0]]), required(("enc_R", "enc_L")), col["gyro_z"],
                    required(("pose_x", "pose_y", "pose_theta")), col["pose_time"], kinds[0],
                    None if seg is None else seg, block([f"true_{s}" for s in STATE]),
                    block([f"est_{s}" for s in STATE]), {})


def write_mcap(log: RobotLog, path: str | Path, tracking: Tracking | None = None, joints: Joints | None = None,
               rate: float | None = mcap_logs.RATE) -> Path:
    """Write ``log`` as MCAP with ROS 2 messages at ``path`` (atomically); ``tracking``: the run's
    point F and its reference, ``joints``: more joints (the arm's) for ``/joint_states``. The
    exact rows on ``/a4wd1/log`` are every row; the standard topics show at most ``rate`` Hz
    (:func:`~a4wd1_codegen.mcap_logs.shown_rows`; None: every row)."""
    mcap_logs.write(log, path, tracking, joints, rate)
    return Path(path)


def read_mcap(path: str | Path) -> RobotLog:
    """Read a log written by :func:`write_mcap`: the same log, exactly."""
    return RobotLog(**mcap_logs.read_fields(path, LOG_FILE_LIMIT))


#: the log formats by suffix: (reader, writer)
FORMATS = {".csv": (read_csv, write_csv), ".mcap": (read_mcap, write_mcap)}


def _format(path: str | Path) -> tuple[Any, Any]:
    suffix = Path(path).suffix.lower()
    if suffix not in FORMATS:
        raise InputError(f"log file {show(path)}: unknown format {suffix or '(no suffix)'!r}; "
                         f"expected {' or '.join(FORMATS)}")
    return FORMATS[suffix]


def read_log(path: str | Path) -> RobotLog:
    """Read a log in any format the project reads, by its suffix (``.csv``, ``.mcap``)."""
    return _format(path)[0](path)


def write_log(log: RobotLog, path: str | Path) -> Path:
    """Write ``log`` in the format its suffix names (``.csv``, ``.mcap``)."""
    return _format(path)[1](log, path)
