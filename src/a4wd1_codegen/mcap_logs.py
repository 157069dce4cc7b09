"""A robot's log as MCAP with ROS 2 messages (CDR, ``ros2msg`` schemas): what Foxglove, rosbag2
and the ``mcap`` tools read, without a ROS install.

:func:`write` takes a :class:`~a4wd1_codegen.logs.RobotLog` (and, optionally, what a run knows
beside it: the arm's joints, the reference of the tracked point F) and writes one MCAP file of one
run; :func:`read_fields` gives back the log's fields exactly (``logs.read_mcap`` builds the
``RobotLog``). ``docs/logs.md`` has the table of topics, messages and frames. In short:

* ``/a4wd1/log`` (``a4wd1_msgs/msg/LogRow``, the schema is in the file): each row of the log
  exactly (times, encoder counts as int64, NaN where no fix arrived); what :func:`read_fields`
  reads, so a log round-trips bit for bit;
* ``/joint_states`` (``sensor_msgs/JointState``): ``wheel_right``, ``wheel_left`` at the encoders'
  angle ``counts * 2 pi / encoder_cpr`` [rad] (when the log's meta has ``encoder_cpr``), their
  true speeds where the log has the truth, and the arm's joints where given;
* ``/imu`` (``sensor_msgs/Imu``, frame ``base_link``): ``angular_velocity.z`` the gyro; per
  REP-145 ``orientation_covariance[0] = -1`` and ``linear_acceleration_covariance[0] = -1`` (not
  measured) and an all-zero ``angular_velocity_covariance`` (not given);
* ``/pose_fix`` (``geometry_msgs/PoseStamped``, frame ``map``): each fix, stamped when it was
  taken, logged when it arrived;
* ``/wheel_command`` (``std_msgs/Float64MultiArray``): the command held from the sample on, its
  one dimension labelled ``V_R,V_L`` (volts) or ``tau_R,tau_L`` (N m), the CSV's names;
* ``/odometry/estimate`` (frame ``odom``, child ``base_link``) and ``/odometry/truth`` (frame
  ``map``, child ``base_link_truth``), ``nav_msgs/Odometry``, twist in the child frame;
* ``/tf_static``: ``map -> odom`` the identity; ``/tf``: ``odom -> base_link`` (the estimate, or
  the truth where the log has no estimate) and ``map -> base_link_truth`` (the truth, when both);
* ``/tracking/reference``, ``/tracking/output`` (``geometry_msgs/PointStamped``, frame ``map``)
  and ``/tracking/error_norm`` (``std_msgs/Float64``, |e| [m]) when the run's F is given.

Axes per REP-103 (x forward, y left, z up; the plane's heading theta about z), frames per REP-105.
``odom`` coincides with ``map``: the stack keeps one pose, its estimate, which the fixes correct
as they arrive; there is no separate drift-free/continuous pair to split it into.

The metadata record ``a4wd1_log`` holds the log's ``inputs``, its ``meta`` (JSON), the
``encoder_cpr`` used for the wheels' angles, the CSV's columns and the standard topics' ``rate``.

Rates: ``/a4wd1/log`` has every row and ``/pose_fix`` every fix; the other topics show at most
:data:`RATE` Hz (:func:`shown_rows`: every row of a log at or below it, every 10th of a 1 kHz
run), what a viewer needs of a run and a tenth of the file of a 1 kHz one; ``write(...,
rate=None)`` writes them at every row. The metadata's ``rate`` records it.

Times: a message's log time is the row's ``t`` in ns (a header stamp the same). A log whose later
segment starts its clock again is shifted: each segment after the first starts
:data:`SEGMENT_GAP` s after the previous one ends (the metadata's ``segment_offsets``); the
exact ``t`` stays in ``/a4wd1/log``. Negative times cannot be stamped and are refused.
"""

from __future__ import annotations

import io
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .errors import InputError
from .iohelpers import atomic_write, read_input, show
from .mcap_bulk import CHUNK_BYTES, BulkWriter, Cdr
from .robot_log import RobotLog

#: the extra that installs the MCAP packages
EXTRA = "mcap"
#: the metadata record's name and the format it declares
METADATA = "a4wd1_log"
FORMAT = "a4wd1 RobotLog 1"
#: the wheels' joint names (right, left: the log's order)
WHEELS = ("wheel_right", "wheel_left")
#: the frames (REP-105)
MAP, ODOM, BASE, BASE_TRUTH = "map", "odom", "base_link", "base_link_truth"
#: the pause between two segments' stamps [s]
SEGMENT_GAP = 1.0
#: the most messages per second the standard topics show [Hz] (``/a4wd1/log`` has every row)
RATE = 100.0

#: every topic a writer may write, and its message type
TOPICS = {
    "/a4wd1/log": "a4wd1_msgs/msg/LogRow",
    "/joint_states": "sensor_msgs/msg/JointState",
    "/imu": "sensor_msgs/msg/Imu",
    "/pose_fix": "geometry_msgs/msg/PoseStamped",
    "/wheel_command": "std_msgs/msg/Float64MultiArray",
    "/odometry/estimate": "nav_msgs/msg/Odometry",
    "/odometry/truth": "nav_msgs/msg/Odometry",
    "/tf": "tf2_msgs/msg/TFMessage",
    "/tf_static": "tf2_msgs/msg/TFMessage",
    "/tracking/reference": "geometry_msgs/msg/PointStamped",
    "/tracking/output": "geometry_msgs/msg/PointStamped",
    "/tracking/error_norm": "std_msgs/msg/Float64",
}

# --- the ROS 2 message definitions (as in their packages: common_interfaces, rcl_interfaces) -------
_DEFS = {
    "builtin_interfaces/Time": "int32 sec\nuint32 nanosec\n",
    "std_msgs/Header": "builtin_interfaces/Time stamp\nstring frame_id\n",
    "std_msgs/Float64": "float64 data\n",
    "std_msgs/MultiArrayDimension": "string label\nuint32 size\nuint32 stride\n",
    "std_msgs/MultiArrayLayout": "MultiArrayDimension[] dim\nuint32 data_offset\n",
    "std_msgs/Float64MultiArray": "MultiArrayLayout layout\nfloat64[] data\n",
    "geometry_msgs/Point": "float64 x\nfloat64 y\nfloat64 z\n",
    "geometry_msgs/Vector3": "float64 x\nfloat64 y\nfloat64 z\n",
    "geometry_msgs/Quaternion": "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n",
    "geometry_msgs/Pose": "Point position\nQuaternion orientation\n",
    "geometry_msgs/PoseStamped": "std_msgs/Header header\nPose pose\n",
    "geometry_msgs/PointStamped": "std_msgs/Header header\nPoint point\n",
    "geometry_msgs/PoseWithCovariance": "Pose pose\nfloat64[36] covariance\n",
    "geometry_msgs/Twist": "Vector3 linear\nVector3 angular\n",
    "geometry_msgs/TwistWithCovariance": "Twist twist\nfloat64[36] covariance\n",
    "geometry_msgs/Transform": "Vector3 translation\nQuaternion rotation\n",
    "geometry_msgs/TransformStamped": "std_msgs/Header header\nstring child_frame_id\nTransform transform\n",
    "sensor_msgs/JointState": "std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\n"
                              "float64[] effort\n",
    "sensor_msgs/Imu": "std_msgs/Header header\ngeometry_msgs/Quaternion orientation\nfloat64[9] orientation_covariance\n"
                       "geometry_msgs/Vector3 angular_velocity\nfloat64[9] angular_velocity_covariance\n"
                       "geometry_msgs/Vector3 linear_acceleration\nfloat64[9] linear_acceleration_covariance\n",
    "nav_msgs/Odometry": "std_msgs/Header header\nstring child_frame_id\ngeometry_msgs/PoseWithCovariance pose\n"
                         "geometry_msgs/TwistWithCovariance twist\n",
    "tf2_msgs/TFMessage": "geometry_msgs/TransformStamped[] transforms\n",
    "a4wd1_msgs/LogRow": (
        "# One row of an a4wd1 RobotLog, exactly as its CSV holds it (SI units; see docs/logs.md).\n"
        "float64 t          # the sample's time [s]\n"
        "float64[2] u       # the command held from t on: [V_R, V_L] volts or [tau_R, tau_L] N m\n"
        "int64[2] encoder   # encoder counts [R, L] since the log's start\n"
        "float64 gyro_z     # the gyro's yaw rate [rad/s]\n"
        "float64[3] pose    # the pose fix [x_G, y_G, theta] that arrived at t; NaN where none did\n"
        "float64 pose_time  # when that fix was taken [s]; NaN where none arrived\n"
        "int64 segment      # rows of one segment are one continuous recording\n"
        "float64[] truth    # the true state [q; qdot] (10) where known, else empty\n"
        "float64[] estimate # the stack's estimate (10) where known, else empty\n"),
}
_SEP = "=" * 80 + "\n"


def _deps(name: str, seen: list[str]) -> None:
    pkg = name.split("/")[0]
    for line in _DEFS[name].splitlines():
        line = line.split("#")[0].strip()
        if not line:
            continue
        base = line.split()[0].split("[")[0]
        if base[0].islower() and "/" not in base:
            continue  # a primitive
        full = base if "/" in base else f"{pkg}/{base}"
        if full not in seen:
            seen.append(full)
            _deps(full, seen)


def msgdef(datatype: str) -> str:
    """The ROS 2 definition text of ``datatype`` (``"sensor_msgs/msg/Imu"``) with its dependencies,
    as rosbag2 writes it into an MCAP schema."""
    name = datatype.replace("/msg/", "/")
    deps: list[str] = []
    _deps(name, deps)
    return _DEFS[name] + "".join(f"{_SEP}MSG: {d}\n{_DEFS[d]}" for d in deps)


def require() -> tuple[Any, Any]:
    """The MCAP packages' reader and ROS 2 decoder, or one line that names the extra that installs
    them (the writer is :mod:`~a4wd1_codegen.mcap_bulk`, numpy only; it needs them neither)."""
    try:
        from mcap.reader import make_reader
        from mcap_ros2.decoder import DecoderFactory
    except ImportError:
        raise InputError(f"MCAP logs need the packages mcap and mcap-ros2-support: pip install "
                         f"'a4wd1-codegen[{EXTRA}]'") from None
    return make_reader, DecoderFactory


@dataclass(frozen=True)
class Tracking:
    """What a run tracked: the point F, true (N, 2), and its reference (N, 2) [m]."""

    y: np.ndarray
    y_d: np.ndarray


@dataclass(frozen=True)
class Joints:
    """More joints for ``/joint_states`` (the arm's): names, positions (N, k) [rad] and, where
    known, velocities (N, k) [rad/s]."""

    names: Sequence[str]
    position: np.ndarray
    velocity: np.ndarray | None = None


def _stamps(log: RobotLog) -> tuple[np.ndarray, list[float]]:
    """Each row's time to stamp [s] (shifted per segment, see the module) and the offsets."""
    out = np.array(log.t, dtype=float)
    offsets = []
    end = -math.inf
    for rows in log.segments:
        shift = 0.0 if log.t[rows][0] > end else end + SEGMENT_GAP - float(log.t[rows][0])
        out[rows] += shift
        offsets.append(shift)
        end = float(out[rows][-1])
    if out.min() < 0.0:
        raise InputError(f"log t starts at {float(log.t.min())!r} s: an MCAP log's times must be >= 0 "
                         "(shift the log's clock)")
    return out, offsets


def encoder_cpr(log: RobotLog) -> float | None:
    """The counts per wheel revolution the log's meta gives (``encoder_cpr``), or None."""
    cpr = log.meta.get("encoder_cpr")
    if cpr is None:
        return None
    if isinstance(cpr, bool) or not isinstance(cpr, (int, float)) or not math.isfinite(cpr) or cpr <= 0:
        raise InputError(f"log meta encoder_cpr = {cpr!r}: expected a number > 0 (counts per wheel revolution)")
    return float(cpr)


def _check_extra(n: int, tracking: Tracking | None, joints: Joints | None) -> None:
    if tracking is not None and (np.shape(tracking.y) != (n, 2) or np.shape(tracking.y_d) != (n, 2)):
        raise InputError(f"tracking: y and y_d must be ({n}, 2), got {np.shape(tracking.y)}, {np.shape(tracking.y_d)}")
    if joints is not None:
        k = len(joints.names)
        if np.shape(joints.position) != (n, k) or (joints.velocity is not None and np.shape(joints.velocity) != (n, k)):
            raise InputError(f"joints: positions (and velocities) must be ({n}, {k}) for the {k} names")


def shown_rows(log: RobotLog, rate: float | None = RATE) -> np.ndarray:
    """The rows the standard topics show at most ``rate`` Hz: in each segment every ``s``-th row
    from its first, ``s = round(1 / (rate * dt))`` (at least 1) for the segment's median step
    ``dt``; so a log sampled at or below the rate keeps every row, a 1 kHz one every 10th at
    100 Hz. ``rate=None``: every row."""
    if rate is None:
        return np.arange(log.n)
    if isinstance(rate, bool) or not isinstance(rate, (int, float)) or not math.isfinite(rate) or rate <= 0:
        raise InputError(f"MCAP rate = {rate!r}: expected a number > 0 [Hz], or None for every row")
    out = []
    for rows in log.segments:
        k = np.arange(log.n)[rows]
        dt = float(np.median(np.diff(log.t[rows]))) if k.size > 1 else math.inf
        out.append(k[::max(1, round(1.0 / (rate * dt)))])
    return np.concatenate(out)


def write(log: RobotLog, path: str | Any, tracking: Tracking | None = None, joints: Joints | None = None,
          rate: float | None = RATE) -> None:
    """Write ``log`` (one run) as MCAP at ``path``, atomically (see the module for the topics).
    ``/a4wd1/log`` has every row, ``/pose_fix`` every fix, the other topics the rows of
    :func:`shown_rows` (at most ``rate`` Hz; None: every row). Laid out a block of rows at a time
    (:mod:`~a4wd1_codegen.mcap_bulk`)."""
    require()
    _check_extra(log.n, tracking, joints)
    stamps, offsets = _stamps(log)
    cpr = encoder_cpr(log)
    ns = np.round(stamps * 1e9).astype(np.int64)
    makers = _makers(log, stamps, ns, cpr, tracking, joints, shown_rows(log, rate))
    per_row = sum((31 + make(rows[:1]).shape[1]) * rows.size / log.n for rows, make in makers.values() if rows.size)
    block = max(1, int(CHUNK_BYTES // per_row))

    def emit(tmp: str) -> None:
        with open(tmp, "wb") as f:
            w = BulkWriter(f, "ros2", f"a4wd1_codegen {_version()}")
            types = dict.fromkeys(TOPICS[t] for t in makers)
            schemas = {ty: w.schema(ty, "ros2msg", msgdef(ty).encode()) for ty in types}
            channels = {t: w.channel(t, "cdr", schemas[TOPICS[t]]) for t in makers}
            w.metadata(METADATA, {"format": FORMAT, "inputs": log.inputs, "meta": json.dumps(log.meta, sort_keys=True),
                                  "encoder_cpr": "" if cpr is None else repr(cpr), "columns": ",".join(log.columns),
                                  "segment_offsets": json.dumps(offsets), "rows": str(log.n),
                                  "rate": "" if rate is None else repr(float(rate))})
            for a in range(0, log.n, block):
                groups = []
                for topic, (rows, make) in makers.items():
                    ks = rows[np.searchsorted(rows, a):np.searchsorted(rows, a + block)]
                    if ks.size:
                        groups.append((channels[topic], ks, ns[ks], make(ks)))
                w.chunk(groups)
            w.finish()

    atomic_write(path, emit)


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version
    try:
        return version("a4wd1-codegen")
    except PackageNotFoundError:
        return "0"


def _makers(log: RobotLog, stamps: np.ndarray, ns: np.ndarray, cpr: float | None, tracking: Tracking | None,
            joints: Joints | None, shown: np.ndarray) -> dict[str, tuple[np.ndarray, Any]]:
    """Per topic :func:`write` writes, in the order written at one time: the rows that have a
    message (increasing; ``shown`` for the standard topics) and the function of rows ``ks`` that
    gives their messages' CDR bytes."""
    assert log.segment is not None  # set by RobotLog.__post_init__
    truth, est, segment = log.truth, log.estimate, log.segment
    names = [*WHEELS, *(joints.names if joints is not None else ())]
    label = ",".join(_label(log.inputs))
    taken = np.maximum(np.round((log.pose_time + (stamps - log.t)) * 1e9), 0.0)

    def zeros(ks: np.ndarray) -> np.ndarray:
        return np.zeros(ks.size)

    def quat(theta: np.ndarray) -> np.ndarray:
        return np.column_stack([zeros(theta), zeros(theta), np.sin(theta / 2), np.cos(theta / 2)])

    def log_row(ks: np.ndarray) -> np.ndarray:
        m = Cdr(ks.size).rows("d", log.t[ks]).rows("d", log.u[ks]).rows("q", log.encoder[ks]).rows("d", log.gyro[ks])
        m.rows("d", log.pose[ks]).rows("d", log.pose_time[ks]).rows("q", segment[ks])
        for extra in (truth, est):
            m.const("I", 0 if extra is None else 10)
            if extra is not None:
                m.rows("d", extra[ks])
        return m.data()

    def joint_states(ks: np.ndarray) -> np.ndarray:
        cols = [] if cpr is None else [log.encoder[ks].astype(np.float64) * 2.0 * math.pi / cpr]
        vel = [] if truth is None else [truth[ks, 8:10]]
        if joints is not None:
            cols = [*(cols or [np.full((ks.size, 2), math.nan)]), np.asarray(joints.position, dtype=float)[ks]]
            vel = [*vel, np.asarray(joints.velocity, dtype=float)[ks]] if vel and joints.velocity is not None else []
        m = Cdr(ks.size).header(ns[ks], "").strings(names)
        for part in (cols, vel):
            a = np.hstack(part) if part else np.zeros((ks.size, 0))
            m.const("I", a.shape[1]).rows("d", a)
        return m.const("I", 0).data()

    def imu(ks: np.ndarray) -> np.ndarray:
        m = Cdr(ks.size).header(ns[ks], BASE).const("d", 0.0, 0.0, 0.0, 1.0).const("d", -1.0, *[0.0] * 8)
        m.const("d", 0.0, 0.0).rows("d", log.gyro[ks]).const("d", *[0.0] * 9)
        return m.const("d", 0.0, 0.0, 0.0).const("d", -1.0, *[0.0] * 8).data()

    def pose_fix(ks: np.ndarray) -> np.ndarray:
        p = log.pose[ks]
        return (Cdr(ks.size).header(taken[ks], MAP).rows("d", p[:, :2]).const("d", 0.0).rows("d", quat(p[:, 2]))
                .data())

    def wheel_command(ks: np.ndarray) -> np.ndarray:
        return Cdr(ks.size).const("I", 1).string(label).const("I", 2, 2, 0, 2).rows("d", log.u[ks]).data()

    def odometry(x: np.ndarray, frame: str, child: str):
        def make(ks: np.ndarray) -> np.ndarray:
            s = x[ks]
            c, n = np.cos(s[:, 2]), np.sin(s[:, 2])
            twist = np.column_stack([c * s[:, 5] + n * s[:, 6], -n * s[:, 5] + c * s[:, 6], zeros(ks), zeros(ks),
                                     zeros(ks), s[:, 7]])
            m = Cdr(ks.size).header(ns[ks], frame).string(child).rows("d", s[:, :2]).const("d", 0.0)
            m.rows("d", quat(s[:, 2])).const("d", *[0.0] * 36).rows("d", twist).const("d", *[0.0] * 36)
            return m.data()
        return make

    def transform(m: Cdr, ks: np.ndarray, frame: str, child: str, s: np.ndarray | None) -> Cdr:
        m.header(ns[ks], frame).string(child)
        if s is None:
            return m.const("d", 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0)
        return m.rows("d", s[ks, :2]).const("d", 0.0).rows("d", quat(s[ks, 2]))

    def tf(ks: np.ndarray) -> np.ndarray:
        pairs = ([(ODOM, BASE, est)] if est is not None else []) + (
            [(ODOM, BASE, truth) if est is None else (MAP, BASE_TRUTH, truth)] if truth is not None else [])
        m = Cdr(ks.size).const("I", len(pairs))
        for frame, child, s in pairs:
            transform(m, ks, frame, child, s)
        return m.data()

    def tf_static(ks: np.ndarray) -> np.ndarray:
        return transform(Cdr(ks.size).const("I", 1), ks, MAP, ODOM, None).data()

    def point(p: np.ndarray):
        return lambda ks: Cdr(ks.size).header(ns[ks], MAP).rows("d", p[ks]).const("d", 0.0).data()

    def error_norm(ks: np.ndarray) -> np.ndarray:
        assert tracking is not None
        e = np.asarray(tracking.y, dtype=float)[ks] - np.asarray(tracking.y_d, dtype=float)[ks]
        return Cdr(ks.size).rows("d", np.hypot(e[:, 0], e[:, 1])).data()

    every = np.arange(log.n)
    out: dict[str, tuple[np.ndarray, Any]] = {
        "/tf_static": (every[:1], tf_static), "/a4wd1/log": (every, log_row), "/joint_states": (shown, joint_states),
        "/imu": (shown, imu), "/pose_fix": (np.flatnonzero(np.isfinite(log.pose_time)), pose_fix),
        "/wheel_command": (shown, wheel_command)}
    if est is not None:
        out["/odometry/estimate"] = (shown, odometry(est, ODOM, BASE))
    if truth is not None:
        out["/odometry/truth"] = (shown, odometry(truth, MAP, BASE_TRUTH))
    out["/tf"] = (shown, tf)
    if tracking is not None:
        out["/tracking/reference"] = (shown, point(np.asarray(tracking.y_d, dtype=float)))
        out["/tracking/output"] = (shown, point(np.asarray(tracking.y, dtype=float)))
        out["/tracking/error_norm"] = (shown, error_norm)
    return {t: out[t] for t in _topics(log, tracking)}


def _topics(log: RobotLog, tracking: Tracking | None) -> dict[str, str]:
    """The topics ``log`` (with ``tracking``) fills."""
    skip = set()
    if not np.isfinite(log.pose_time).any():
        skip.add("/pose_fix")
    if log.estimate is None:
        skip.add("/odometry/estimate")
    if log.truth is None:
        skip.add("/odometry/truth")
    if log.estimate is None and log.truth is None:
        skip.add("/tf")
    if tracking is None:
        skip |= {"/tracking/reference", "/tracking/output", "/tracking/error_norm"}
    return {t: ty for t, ty in TOPICS.items() if t not in skip}


def topics(log: RobotLog, tracking: bool = False) -> tuple[str, ...]:
    """The topics :func:`write` writes for ``log`` (and a run's F, with ``tracking``)."""
    dummy = Tracking(np.zeros((log.n, 2)), np.zeros((log.n, 2))) if tracking else None
    return tuple(_topics(log, dummy))


def _label(inputs: str) -> tuple[str, str]:
    return ("V_R", "V_L") if inputs == "volts" else ("tau_R", "tau_L")


def read_fields(path: str | Any, limit: int) -> dict[str, Any]:
    """The fields of the log in the MCAP file ``path`` (at most ``limit`` bytes), as
    ``RobotLog(**fields)`` takes them: read from ``/a4wd1/log`` and the ``a4wd1_log`` metadata."""
    make_reader, DecoderFactory = require()
    raw = read_input(path, limit, "log file")
    name = show(path)
    try:
        reader = make_reader(io.BytesIO(raw), decoder_factories=[DecoderFactory()])
        info = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
        if METADATA not in info:
            raise InputError(f"log file {name}: an MCAP file without the {METADATA!r} metadata record; "
                             "not a log a4wd1 wrote (its /a4wd1/log topic holds the rows)")
        head = info[METADATA]
        rows = [(msg.sequence, dec) for _, _, msg, dec in reader.iter_decoded_messages(topics=["/a4wd1/log"])]
    except InputError:
        raise
    except Exception as exc:  # the mcap packages' own errors on a damaged or foreign file
        raise InputError(f"log file {name}: not a readable MCAP file ({type(exc).__name__}: "
                         f"{' '.join(str(exc).split())[:200]})") from None
    if head.get("format") != FORMAT:
        raise InputError(f"log file {name}: metadata format {head.get('format')!r}, expected {FORMAT!r}")
    rows.sort(key=lambda r: r[0])
    if len(rows) != int(head.get("rows", -1)):
        raise InputError(f"log file {name}: {len(rows)} rows on /a4wd1/log, the metadata says {head.get('rows')}")
    if not rows:
        raise InputError(f"log file {name}: no rows on /a4wd1/log")
    msgs = [r[1] for r in rows]

    def opt(attr: str) -> np.ndarray | None:
        vals = [list(getattr(m, attr)) for m in msgs]
        if all(len(v) == 0 for v in vals):
            return None
        if any(len(v) != 10 for v in vals):
            raise InputError(f"log file {name}: {attr} must have 10 entries on every row or none")
        return np.array(vals, dtype=np.float64)

    try:
        meta = json.loads(head.get("meta", "{}"))
    except json.JSONDecodeError:
        raise InputError(f"log file {name}: the metadata's meta is not JSON") from None
    return {"t": np.array([m.t for m in msgs], dtype=np.float64),
            "u": np.array([list(m.u) for m in msgs], dtype=np.float64),
            "encoder": np.array([list(m.encoder) for m in msgs], dtype=np.int64),
            "gyro": np.array([m.gyro_z for m in msgs], dtype=np.float64),
            "pose": np.array([list(m.pose) for m in msgs], dtype=np.float64),
            "pose_time": np.array([m.pose_time for m in msgs], dtype=np.float64),
            "inputs": head.get("inputs", "volts"),
            "segment": np.array([m.segment for m in msgs], dtype=np.int64),
            "truth": opt("truth"), "estimate": opt("estimate"),
            "meta": meta if isinstance(meta, dict) else {}}


def metadata(path: str | Any, limit: int) -> Mapping[str, dict[str, str]]:
    """Every metadata record of the MCAP file ``path`` by name."""
    make_reader, _ = require()
    reader = make_reader(io.BytesIO(read_input(path, limit, "log file")))
    return {m.name: dict(m.metadata) for m in reader.iter_metadata()}
