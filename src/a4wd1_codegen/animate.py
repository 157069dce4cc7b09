"""Runs you can watch: a run drawn frame by frame as a GIF (matplotlib's Pillow writer) or an MP4
(its ffmpeg writer, where ffmpeg is installed).

>>> animate("run.csv", "run.gif")                       # a CSV of ``a4wd1 simulate --csv``
>>> animate("run.mcap", "run.gif")                      # a run written by ``--mcap`` (docs/logs.md)
>>> animate(simulate("test2"), "test2.gif", fps=10, speed=2)
>>> animate(run_manipulator(), "manipulator.gif")       # with the arm's side view below

Each frame shows the robot from above: the platform's body (a rectangle of the platform's
dimensions, :func:`a4wd1_codegen.arm.platform_shape`) at G with its heading, the four wheels, the
front point F, the desired path, the trail of F so far and the time. Where the run has the arm's
joints (a mobile manipulator's run, or a CSV with the columns ``psi, alpha, beta, gamma``), the arm
is drawn from above too, and its side view (the platform's x-z plane, seen from its right, x
ahead) goes below, with the gripper's target where the run has it.

Frames are the run's samples nearest to ``t_0 + k speed / fps`` (k = 0, 1, ...): a run of D
seconds gives ``floor(D fps / speed) + 1`` frames, played at ``fps``.

What is read from a CSV (:data:`REQUIRED`, the columns of ``a4wd1_codegen.simulate.CSV_COLUMNS``
and ``SKID_CSV_COLUMNS`` that the drawing needs, and optionally :data:`ARM_COLUMNS`): the robot's
dimensions are those of the preset of the model whose columns the CSV has (the paper's, the
skid-steer model's with ``dx_G``, the mobile manipulator's with the arm's joints), or of ``robot``.

What is read from an MCAP file (:func:`read_mcap`; one run written by ``--mcap``,
:mod:`~a4wd1_codegen.mcap_logs`): the rows that ``/joint_states`` shows (at most 100 Hz), at their
log times; G and theta the truth's on ``/a4wd1/log`` (the estimate's in a log without the truth);
F on ``/tracking/output`` (else the point ``f_G`` ahead of G), its reference on
``/tracking/reference`` where the file has it (else no desired path is drawn); the arm's joints
where ``/joint_states`` names all of :data:`ARM_COLUMNS` (then the preset mobile manipulator's
dimensions), else the skid-steer model's preset (the paper's for a ``simulate`` run on it).
"""

from __future__ import annotations

import csv
import io
import math
import os
import shutil
from dataclasses import dataclass
from pathlib import Path
from types import SimpleNamespace
from typing import Any, NamedTuple

import numpy as np

from . import mcap_logs
from .arm import ArmParams, PlatformShape, platform_shape
from .checks import in_range
from .contract import JOINTS
from .errors import InputError
from .iohelpers import atomic_write, check_output, read_input
from .logs import LOG_FILE_LIMIT
from .logs import read_mcap as read_log
from .manipulator import ManipulatorResult
from .params import Params, RigidBodyParams, SkidSteerParams
from .plots import _figure
from .simulate import SimResult
from .whole_body import ManipulatorParams

#: file types and matplotlib's writers
FORMATS = {".gif": "pillow", ".mp4": "ffmpeg"}
#: the columns an animation needs
REQUIRED = ("t", "x_G", "y_G", "theta", "x_F", "y_F", "x_d", "y_d")
#: the arm's joints, drawn where all four are present
ARM_COLUMNS = tuple(JOINTS)
DPI = 100


@dataclass(frozen=True)
class Track:
    """What an animation draws, a row per sample: ``t`` (N,), G (N, 2), ``theta`` (N,), F and its
    reference (N, 2); the arm's joints ``q_a`` (N, 4) and the gripper's target (N, 3, world) where
    the run has them; the platform (its parameters) and the arm (``ArmParams``, with ``q_a``)."""

    t: np.ndarray
    G: np.ndarray
    theta: np.ndarray
    F: np.ndarray
    F_d: np.ndarray | None  # None: a run without a reference (no desired path drawn)
    platform: Any
    q_a: np.ndarray | None = None
    arm: ArmParams | None = None
    target: np.ndarray | None = None
    title: str = ""

    @property
    def duration(self) -> float:
        return float(self.t[-1] - self.t[0])


class Animation(NamedTuple):
    """What :func:`animate` wrote: the file, its frames, their size [px] and rate [1/s]."""

    path: Path
    frames: int
    width: int
    height: int
    fps: int


# --- the run's data ---------------------------------------------------------------------------------

def _platform_and_arm(robot: Any) -> tuple[Any, ArmParams | None]:
    if isinstance(robot, ManipulatorParams):
        return robot.platform, robot.arm
    return robot, None


def _preset(columns: set[str]) -> Any:
    if set(ARM_COLUMNS) <= columns:
        return ManipulatorParams.paper()
    return SkidSteerParams.paper() if "dx_G" in columns else Params.paper()


def read_csv(path: str | os.PathLike, robot: Any = None) -> Track:
    """The run in a CSV file (columns :data:`REQUIRED`, optionally :data:`ARM_COLUMNS`); a missing
    column, an unreadable number or fewer than two samples is an :class:`InputError`."""
    name = str(path)
    try:
        lines = Path(path).read_text(encoding="utf-8").splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read run {name!r}: {getattr(exc, 'strerror', None) or exc}") from None
    if not lines or not lines[0].strip():
        raise InputError(f"run {name!r} is empty: expected a header with the columns {', '.join(REQUIRED)}")
    header = [h.strip() for h in next(csv.reader([lines[0]]))]
    missing = [c for c in REQUIRED if c not in header]
    if missing:
        raise InputError(f"run {name!r} lacks the column{'s' if len(missing) > 1 else ''} {', '.join(missing)}: "
                         f"an animation needs {', '.join(REQUIRED)} (the CSV of a4wd1 simulate --csv)")
    arm_cols = [c for c in ARM_COLUMNS if c in header]
    if arm_cols and len(arm_cols) < len(ARM_COLUMNS):
        lack = [c for c in ARM_COLUMNS if c not in header]
        raise InputError(f"run {name!r} has the arm's column{'s' if len(arm_cols) > 1 else ''} {', '.join(arm_cols)} "
                         f"but lacks {', '.join(lack)}: the arm needs all of {', '.join(ARM_COLUMNS)}")
    body = [(k + 1, ln) for k, ln in enumerate(lines[1:], start=1) if ln.strip()]
    if len(body) < 2:
        raise InputError(f"run {name!r} has {len(body)} sample{'s' if len(body) != 1 else ''}: an animation needs at least two")
    try:
        data = np.loadtxt([ln for _, ln in body], delimiter=",", ndmin=2)
        if data.shape[1] != len(header):
            raise ValueError
    except ValueError:  # find the line, for the message
        for number, ln in body:
            values = ln.split(",")
            if len(values) != len(header):
                raise InputError(f"run {name!r}, line {number}: {len(values)} values for {len(header)} columns") from None
            try:
                [float(v) for v in values]
            except ValueError:
                raise InputError(f"run {name!r}, line {number}: a value is not a number") from None
        raise InputError(f"run {name!r}: not a table of numbers under its header") from None
    col = {c: data[:, header.index(c)] for c in header}
    robot = _preset(set(header)) if robot is None else robot
    platform, arm = _platform_and_arm(robot)
    q_a = np.column_stack([col[c] for c in ARM_COLUMNS]) if arm_cols else None
    if q_a is not None and arm is None:
        raise InputError(f"run {name!r} has the arm's joints but robot = {type(robot).__name__}: "
                         "pass ManipulatorParams to draw the arm")
    return _checked(Track(col["t"], np.column_stack([col["x_G"], col["y_G"]]), col["theta"],
                          np.column_stack([col["x_F"], col["y_F"]]), np.column_stack([col["x_d"], col["y_d"]]),
                          platform, q_a, arm if q_a is not None else None, title=Path(name).stem), name)


def _checked(track: Track, name: str) -> Track:
    t = track.t
    if t.size < 2:
        raise InputError(f"run {name!r} has {t.size} sample{'s' if t.size != 1 else ''}: an animation needs at least two")
    if not np.all(np.isfinite(t)) or not np.all(np.diff(t) > 0):
        raise InputError(f"run {name!r}: its times t must be finite and increasing")
    arrays = [track.G, track.theta, track.F] + [a for a in (track.F_d, track.q_a) if a is not None]
    if not all(np.all(np.isfinite(a)) for a in arrays):
        raise InputError(f"run {name!r} has non-finite positions or angles (a diverged run): nothing to draw")
    return track


#: the topics :func:`read_mcap` reads beside the log's rows
MCAP_TOPICS = ("/joint_states", "/tracking/output", "/tracking/reference")


def read_mcap(path: str | os.PathLike, robot: Any = None) -> Track:
    """The run in an MCAP file written by ``--mcap`` (see the module); a file that is not such a
    log, a log without the truth or the estimate, or fewer than two samples is an :class:`InputError`."""
    name = str(path)
    log = read_log(Path(path))
    state = log.truth if log.truth is not None else log.estimate
    if state is None:
        raise InputError(f"run {name!r} has neither the truth nor the estimate on /a4wd1/log: no pose to draw")
    make_reader, DecoderFactory = mcap_logs.require()
    got: dict[str, dict[int, tuple[Any, int]]] = {t: {} for t in MCAP_TOPICS}
    reader = make_reader(io.BytesIO(read_input(path, LOG_FILE_LIMIT, "log file")), decoder_factories=[DecoderFactory()])
    for _, channel, message, decoded in reader.iter_decoded_messages(topics=list(MCAP_TOPICS)):
        got[channel.topic][message.sequence] = (decoded, message.log_time)
    states = got["/joint_states"]
    rows = np.array(sorted(states), dtype=np.int64)
    if rows.size and (rows[-1] >= log.n or rows[0] < 0):
        raise InputError(f"run {name!r}: /joint_states names rows beyond the log's {log.n}")
    t = np.array([states[k][1] for k in rows.tolist()], dtype=np.float64) * 1e-9

    def points(topic: str) -> np.ndarray | None:
        have = got[topic]
        if not all(k in have for k in rows.tolist()):
            return None
        return np.array([[have[k][0].point.x, have[k][0].point.y] for k in rows.tolist()], dtype=np.float64)

    q_a = None
    if rows.size:
        names = list(states[int(rows[0])][0].name)
        if set(ARM_COLUMNS) <= set(names):
            at = [names.index(c) for c in ARM_COLUMNS]
            q_a = np.array([[states[k][0].position[i] for i in at] for k in rows.tolist()], dtype=np.float64)
    if robot is None:
        robot = (ManipulatorParams.paper() if q_a is not None else
                 Params.paper() if log.meta.get("plant") == Params.MODEL else SkidSteerParams.paper())
    platform, arm = _platform_and_arm(robot)
    if q_a is not None and arm is None:
        q_a = None  # the arm is drawn with ManipulatorParams only
    G, theta = state[rows, :2], state[rows, 2]
    F = points("/tracking/output")
    if F is None:
        f_G = float(getattr(platform, "f_G", 0.0))
        F = G + f_G * np.column_stack([np.cos(theta), np.sin(theta)])
    return _checked(Track(t, G, theta, F, points("/tracking/reference"), platform, q_a, arm if q_a is not None else None,
                          title=Path(name).stem), name)


def track_of(run: Any, robot: Any = None) -> Track:
    """The :class:`Track` of a run: a CSV or MCAP path (by its suffix), a ``SimResult``
    (``a4wd1_codegen.simulate``) or a ``ManipulatorResult`` (``a4wd1_codegen.manipulator``; its
    robot the preset unless ``robot``)."""
    if isinstance(run, Track):
        return _checked(run, run.title or "run")
    if isinstance(run, (str, os.PathLike)):
        if Path(run).suffix.lower() == ".mcap":
            return read_mcap(run, robot)
        return read_csv(run, robot)
    if isinstance(run, SimResult):
        platform, _ = _platform_and_arm(run.plant if robot is None else robot)
        return _checked(Track(run.t, run.x[:, :2], run.theta, run.y, run.y_d, platform,
                              title=f"{run.scenario.name} ({run.plant.MODEL} plant)"), run.scenario.name)
    if isinstance(run, ManipulatorResult):
        robot = ManipulatorParams.paper() if robot is None else robot
        platform, arm = _platform_and_arm(robot)
        if arm is None:
            raise InputError(f"robot = {type(robot).__name__}: a mobile manipulator's run needs ManipulatorParams")
        return _checked(Track(run.t, run.x[:, :2], run.x[:, 2], run.F, run.F_d, platform, run.x[:, 5:9], arm,
                              run.gripper_d[:, :3], title=run.label or "mobile manipulator"), run.label or "manipulator")
    raise InputError(f"run = {type(run).__name__}: expected a CSV or MCAP path, a SimResult or a ManipulatorResult")


# --- the output ------------------------------------------------------------------------------------

def ffmpeg_available() -> bool:
    """An ffmpeg for the MP4 writer: ``$A4WD1_FFMPEG`` if set, else one on the PATH, else the one
    the ``imageio-ffmpeg`` package ships (installed with the dev extras)."""
    import matplotlib
    from matplotlib import animation

    given = os.environ.get("A4WD1_FFMPEG")
    if given:
        matplotlib.rcParams["animation.ffmpeg_path"] = given
    elif not shutil.which(str(matplotlib.rcParams["animation.ffmpeg_path"])):
        try:  # optional: a static ffmpeg in a wheel
            import imageio_ffmpeg

            matplotlib.rcParams["animation.ffmpeg_path"] = imageio_ffmpeg.get_ffmpeg_exe()
        except (ImportError, RuntimeError):
            pass
    return bool(animation.writers.is_available("ffmpeg"))


def check_animation_output(out: str | os.PathLike) -> Path:
    """The path ``out`` after every check, before any work: a writable .gif or .mp4 (an .mp4 only
    where ffmpeg is installed)."""
    path = check_output(out, suffixes=tuple(FORMATS))
    if path.suffix.lower() == ".mp4" and not ffmpeg_available():
        raise InputError(f"cannot write {str(out)!r}: MP4 needs ffmpeg, which is not installed; "
                         "install it (apt-get install ffmpeg) or write a .gif")
    return path


def frame_count(duration: float, fps: float, speed: float) -> int:
    """Frames of a run of ``duration`` seconds at ``fps`` frames per second of playback and
    ``speed`` seconds of run per second of playback: floor(duration fps / speed) + 1."""
    return int(math.floor(duration * fps / speed + 1e-9)) + 1


def frame_size(track: Track, width: int = 480) -> tuple[int, int]:
    """The frames' [width, height] in pixels for ``track``: ``width`` (made even), and the height
    that shows the view from above at the aspect of the run's extent (between 0.45 and 1.25 of
    the width), plus the arm's side view below where the run has the arm (even, as MP4's encoder
    needs)."""
    return _layout(track, width)["size"]


def _check_settings(fps: Any, speed: Any, width: Any) -> tuple[int, float, int]:
    """fps a whole number in [1, 60], speed in (0, 1000], width a whole number of pixels in [160, 1920]."""
    f = in_range(fps, "fps", 1.0, 60.0, lo_open=False)
    if f != int(f):
        raise InputError(f"fps = {f:g}: must be a whole number of frames per second")
    speed = in_range(speed, "speed", 0.0, 1000.0)
    w = in_range(width, "width", 160, 1920, lo_open=False, unit="px")
    if w != int(w):
        raise InputError(f"width = {w:g}: must be a whole number of pixels")
    return int(f), speed, int(w)


# --- the drawing -----------------------------------------------------------------------------------

def _shape(platform: Any) -> PlatformShape:
    """The platform's shape; a model without the wheelbase (the paper's) borrows the rigid-body
    preset's a, I_wz and m_w with its own r and L."""

    if hasattr(platform, "a") and hasattr(platform, "I_wz"):
        return platform_shape(platform)
    ref = RigidBodyParams.paper()
    return platform_shape(SimpleNamespace(a=ref.a, I_wz=ref.I_wz, m_w=ref.m_w, r=platform.r, L=platform.L))


def _wheelbase(platform: Any) -> float:
    return float(getattr(platform, "a", RigidBodyParams.paper().a))


def _rect(cx: float, cy: float, length: float, width: float) -> np.ndarray:
    """Corners (4, 2) of a rectangle centred at (cx, cy), in the body frame."""
    hx, hy = length / 2, width / 2
    return np.array([[cx - hx, cy - hy], [cx + hx, cy - hy], [cx + hx, cy + hy], [cx - hx, cy + hy]])


def _arm_points(arm: ArmParams, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The shoulder, elbow, wrist and tool point of the joints ``q`` (4,) or (4, N): their reach
    from the yaw axis and their height, (4,) or (4, N) each."""
    _, a, b, g = q
    angles = np.array([a, a + b, a + b + g])
    lengths = np.array([arm.L_1, arm.L_2, arm.L_3]).reshape((3,) + (1,) * (angles.ndim - 1))
    zero = np.zeros((1,) + angles.shape[1:])
    rho = np.concatenate([zero, np.cumsum(lengths * np.cos(angles), axis=0)])
    z = arm.h_0 + np.concatenate([zero, np.cumsum(lengths * np.sin(angles), axis=0)])
    return rho, z


def _layout(track: Track, width: int) -> dict[str, Any]:
    """The frame's size and the views' limits and places [px] (see :func:`frame_size`)."""
    w = 2 * (int(width) // 2)
    k = w / 480
    left, right, top_m, bottom = 62 * k, 14 * k, 26 * k, 42 * k
    p, shape = track.platform, _shape(track.platform)
    f_G, r = float(p.f_G), float(p.r)
    pad = 0.5 * math.hypot(shape.length, shape.width + shape.wheel_width) + 0.05
    arm = track.arm if track.q_a is not None else None
    ref = track.F if track.F_d is None else track.F_d
    pts = [track.G - pad, track.G + pad, ref - 0.05, ref + 0.05]
    if arm is not None and track.q_a is not None:  # the arm's reach over the run, seen from above
        rho, z = _arm_points(arm, track.q_a.T)
        heading = track.theta + track.q_a[:, 0]
        base = track.G + f_G * np.column_stack([np.cos(track.theta), np.sin(track.theta)])
        tips = np.stack([base[:, 0, None] + rho.T * np.cos(heading)[:, None],
                         base[:, 1, None] + rho.T * np.sin(heading)[:, None]], axis=-1).reshape(-1, 2)
        pts += [tips - 0.03, tips + 0.03]
    allp = np.vstack(pts)
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    aw = w - left - right
    ah = float(np.clip(aw * (hi[1] - lo[1]) / (hi[0] - lo[0]), 0.45 * w, 1.25 * w))
    out: dict[str, Any] = {"top_lim": (lo, hi), "shape": shape}
    side_h = 0.0
    if arm is not None and track.q_a is not None:  # the arm's extent over the run, from the side
        x_arm = f_G + rho * np.cos(track.q_a[:, 0])
        z_top = [float(z.max())] + ([float(track.target[:, 2].max())] if track.target is not None else [])
        xs = (min(-shape.length / 2 - r, float(x_arm.min())) - 0.02, max(shape.length / 2 + r, float(x_arm.max())) + 0.03)
        zs = (-0.01, max(arm.h_0, *z_top) + 0.04)
        side_h = aw * (zs[1] - zs[0]) / (xs[1] - xs[0])
        out["side_lim"] = (xs, zs)
    gap = bottom if arm is not None else 0.0
    h = 2 * round((top_m + ah + bottom + gap + side_h) / 2)
    out["top_box"] = (left / w, (h - top_m - ah) / h, aw / w, ah / h)
    if arm is not None:
        out["side_box"] = (left / w, bottom / h, aw / w, side_h / h)
    out["size"] = (w, h)
    out["font"] = max(6.0, 7.5 * k)
    return out


def _render(track: Track, layout: dict[str, Any], step: float):
    """The figure and ``frame(i, at)``, which puts the robot at the sample ``i`` (the frames are
    ``step`` seconds of the run apart). Everything that does not move is drawn once into a background image,
    hidden, and the image shown behind the moving artists: each frame renders only those."""
    from matplotlib.patches import Circle, Polygon


    plt = _figure()
    w, h = layout["size"]
    fig = plt.figure(figsize=(w / DPI, h / DPI), dpi=DPI)
    p, shape = track.platform, layout["shape"]
    a, r, half_track, f_G = _wheelbase(p), float(p.r), float(p.L) / 2, float(p.f_G)
    small = layout["font"]
    digits = max(1, math.ceil(-math.log10(step) - 1e-9))  # a stamp that tells each frame from the next
    static: list[Any] = []
    body_colour = (0.85, 0.45, 0.15, 0.9)

    def axes(box, lim_x, lim_y, xlabel, ylabel):
        ax = fig.add_axes(box)
        ax.set_xlim(*lim_x)
        ax.set_ylim(*lim_y)
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(True, alpha=0.3)
        ax.tick_params(labelsize=small)
        ax.set_xlabel(xlabel, fontsize=small)
        ax.set_ylabel(ylabel, fontsize=small)
        return ax

    (lo, hi) = layout["top_lim"]
    top = axes(layout["top_box"], (lo[0], hi[0]), (lo[1], hi[1]), "x [m]", "y [m]")
    static.append(top.set_title(track.title, fontsize=small + 1))
    if track.F_d is not None:
        static += top.plot(track.F_d[:, 0], track.F_d[:, 1], "--", color="0.35", lw=1.0, label="desired path")
    trail, = top.plot([], [], color="tab:blue", lw=1.4, label="F's trail")
    body = top.add_patch(Polygon(_rect(0, 0, shape.length, shape.width), closed=True, fc=body_colour, ec="0.2", lw=0.8))
    wheels = []
    for x in (a, -a):
        for y in (half_track, -half_track):
            corners = _rect(x, y, 2 * r, shape.wheel_width)
            wheels.append((top.add_patch(Polygon(corners, closed=True, fc="0.1", ec="0.1")), corners))
    F_dot, = top.plot([], [], "o", color="tab:blue", ms=4, zorder=5, label="F")
    F_ref, = top.plot([], [], "x", color="tab:red", ms=6, mew=1.5, zorder=5,
                      label="desired F" if track.F_d is not None else None)
    arm_top, = top.plot([], [], "-", color="0.45", lw=2.5, solid_capstyle="round", zorder=4)
    stamp = top.text(0.02, 0.97, "", transform=top.transAxes, va="top", fontsize=small + 1, family="monospace")
    static.append(top.legend(loc="lower right", fontsize=small - 1, framealpha=0.8))
    moving = [body, trail, F_dot, F_ref, stamp, *(wp for wp, _ in wheels)]

    side = arm_side = target = angle = None
    arm = track.arm if track.q_a is not None else None
    if arm is not None:  # the platform's x-z plane, from its right
        xs, zs = layout["side_lim"]
        side = axes(layout["side_box"], xs, zs, "ahead of G [m]", "z [m]")
        static.append(side.axhline(0.0, color="0.3", lw=1.0))
        static.append(side.add_patch(Polygon(_rect(0, shape.z, shape.length, shape.height), closed=True, fc=body_colour,
                                             ec="0.2", lw=0.8)))
        for x in (a, -a):
            static.append(side.add_patch(Circle((x, r), r, fc="0.15", ec="0.1")))
        post = min(shape.z + shape.height / 2, arm.h_0)
        static.append(side.add_patch(Polygon(_rect(f_G, (post + arm.h_0) / 2, 2 * arm.r_base, arm.h_0 - post),
                                             closed=True, fc="0.25", ec="0.1")))
        arm_side, = side.plot([], [], "o-", color="0.45", lw=3, ms=4, mfc="0.15", solid_capstyle="round")
        target, = side.plot([], [], "x", color="tab:red", ms=6, mew=1.5, label="gripper's target")
        angle = side.text(0.01, 0.95, "", transform=side.transAxes, va="top", fontsize=small, family="monospace")
        if track.target is not None:
            static.append(side.legend(loc="lower right", fontsize=small - 1, framealpha=0.8))
        moving += [arm_top, arm_side, target, angle]

    # the background: the figure without the moving artists, then everything static hidden
    for art in moving:
        art.set_visible(False)
    fig.canvas.draw()
    background = np.asarray(fig.canvas.buffer_rgba()).copy()
    for art in static:
        art.set_visible(False)
    for ax in fig.axes:
        ax.set_axis_off()
    fig.patch.set_visible(False)
    fig.figimage(background, xo=0, yo=0, origin="upper", zorder=-1)
    for art in moving:
        art.set_visible(True)

    keep = np.arange(0, track.t.size, max(1, track.t.size // 4000))  # the trail: 4000 points at most

    def frame(i: int, at: float) -> None:
        """The robot at the sample ``i``, the stamp the frame's time ``at`` (from the run's start)."""
        c, s = math.cos(track.theta[i]), math.sin(track.theta[i])
        Rm = np.array([[c, -s], [s, c]])
        G = track.G[i]
        body.set_xy(_rect(0, 0, shape.length, shape.width) @ Rm.T + G)
        for wp, corners in wheels:
            wp.set_xy(corners @ Rm.T + G)
        past = keep[:np.searchsorted(keep, i)]
        trail.set_data(np.r_[track.F[past, 0], track.F[i, 0]], np.r_[track.F[past, 1], track.F[i, 1]])
        F_dot.set_data([track.F[i, 0]], [track.F[i, 1]])
        if track.F_d is not None:
            F_ref.set_data([track.F_d[i, 0]], [track.F_d[i, 1]])
        stamp.set_text(f"t = {at:{digits + 4}.{digits}f} s")
        if arm is not None and track.q_a is not None:
            assert arm_side is not None and target is not None and angle is not None
            q = track.q_a[i]
            rho, z = _arm_points(arm, q)
            base = G + f_G * np.array([c, s])
            heading = track.theta[i] + q[0]
            arm_top.set_data(base[0] + rho * math.cos(heading), base[1] + rho * math.sin(heading))
            arm_side.set_data(f_G + rho * math.cos(q[0]), z)
            angle.set_text(f"psi {math.degrees(q[0]):+5.1f} deg")
            if track.target is not None:
                rel = Rm.T @ (track.target[i, :2] - G)
                target.set_data([rel[0]], [track.target[i, 2]])

    return plt, fig, frame


def _one_palette(path: str, fps: float) -> None:
    """Re-save the GIF at ``path`` with one palette for all its frames (taken from the first and
    the last), without dithering: a pixel that does not change keeps its index, and Pillow's
    optimizer stores only what moves (a third of the size of a palette per frame)."""
    from PIL import Image, ImageSequence

    with Image.open(path) as im:
        frames = [f.convert("RGB") for f in ImageSequence.Iterator(im)]
    both = Image.new("RGB", (frames[0].width, 2 * frames[0].height))
    both.paste(frames[0], (0, 0))
    both.paste(frames[-1], (0, frames[0].height))
    palette = both.quantize(colors=128, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE)
    out = [f.quantize(palette=palette, dither=Image.Dither.NONE) for f in frames]
    # GIF times frames in hundredths of a second: each frame's share of the clock, so that frame k
    # starts within 5 ms of k / fps (15 fps: 70, 60, 70, 70, 60, ... ms)
    starts = [10 * round(100 * k / fps) for k in range(len(out) + 1)]
    out[0].save(path, format="GIF", save_all=True, append_images=out[1:], duration=list(np.diff(starts).tolist()),
                loop=0, optimize=True)


def frame_samples(track: Track, fps: float, speed: float) -> np.ndarray:
    """The sample shown in each frame: the one nearest to t_0 + k speed / fps."""
    n = frame_count(track.duration, fps, speed)
    times = float(track.t[0]) + np.arange(n) * speed / fps
    index = np.clip(np.searchsorted(track.t, times), 0, track.t.size - 1)
    prev = np.maximum(index - 1, 0)
    return np.where(np.abs(track.t[prev] - times) <= np.abs(track.t[index] - times), prev, index)


def animate(run: Any, out: str | os.PathLike, fps: int = 15, speed: float = 1.0, width: int = 480,
            robot: Any = None) -> Animation:
    """Draw ``run`` (a CSV or MCAP path, a ``SimResult`` or a ``ManipulatorResult``) into ``out`` (.gif, or
    .mp4 where ffmpeg is installed): ``fps`` frames per second of playback, ``speed`` seconds of
    the run per second of playback, frames ``width`` pixels wide. ``robot``: the parameters whose
    dimensions are drawn (default: the run's plant, or the preset of the CSV's model). The output
    and the settings are checked before the run is read."""
    path = check_animation_output(out)
    fps, speed, width = _check_settings(fps, speed, width)
    track = track_of(run, robot)
    samples = frame_samples(track, fps, speed)
    layout = _layout(track, width)
    plt, fig, frame = _render(track, layout, speed / fps)
    suffix = path.suffix.lower()
    try:
        from matplotlib import animation

        writer = (animation.PillowWriter(fps=fps) if FORMATS[suffix] == "pillow"
                  else animation.FFMpegWriter(fps=fps, codec="h264", extra_args=["-pix_fmt", "yuv420p"]))

        def write(tmp: str) -> None:
            named = tmp + suffix  # the writers choose the format by the file's extension
            try:
                with writer.saving(fig, named, dpi=DPI):
                    for k, i in enumerate(samples):
                        frame(int(i), k * speed / fps)
                        writer.grab_frame()
                if suffix == ".gif":
                    _one_palette(named, fps)
                os.replace(named, tmp)
            finally:
                if os.path.exists(named):
                    os.unlink(named)

        atomic_write(out, write)
    finally:
        plt.close(fig)
    w, h = layout["size"]
    return Animation(path, int(samples.size), w, h, fps)


__all__ = ["animate", "read_csv", "read_mcap", "track_of", "Track", "Animation", "frame_count", "frame_size",
           "frame_samples", "check_animation_output", "REQUIRED", "ARM_COLUMNS", "FORMATS"]
