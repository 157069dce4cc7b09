"""Runs you can watch (``a4wd1_codegen.animate``, ``a4wd1 animate``, ``a4wd1 simulate --animate``):
a GIF of a paper run, a skid-steer run and a mobile manipulator run, each with the frames that its
duration, fps and speed give, of the size the layout gives; an MP4 without ffmpeg and a CSV
without the columns an animation needs are one-line errors, before any work."""

from __future__ import annotations

import csv
import os
import subprocess
import sys

import numpy as np
import pytest
from PIL import Image

import a4wd1_codegen.animate as an
from a4wd1_codegen import InputError
from a4wd1_codegen.simulate import CSV_COLUMNS, SKID_CSV_COLUMNS, simulate

DURATION = 2.0


def cli(*args: str, env: dict | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "a4wd1_codegen", *args], capture_output=True, text=True, env=env,
                          timeout=300)


def opened(path) -> tuple[int, tuple[int, int], int]:
    """Frames, size and playing time [ms] of a GIF, by Pillow."""
    with Image.open(path) as im:
        assert im.format == "GIF"
        total = 0
        for k in range(im.n_frames):
            im.seek(k)
            total += im.info["duration"]
        return im.n_frames, im.size, total


@pytest.fixture(scope="module")
def paper_csv(tmp_path_factory):
    path = tmp_path_factory.mktemp("runs") / "test2.csv"
    simulate("test2", duration=DURATION).to_csv(str(path))
    return path


@pytest.fixture(scope="module")
def skid_run():
    return simulate("test2-skid-ctrl", duration=DURATION)


def test_frames_follow_duration_fps_and_speed():
    assert an.frame_count(20.0, 15, 1.0) == 301
    assert an.frame_count(20.0, 10, 2.0) == 101
    assert an.frame_count(2.0, 15, 3.0) == 11  # 2 s * 15 / 3 = 10 intervals
    assert an.frame_count(2.05, 10, 1.0) == 21  # the last partial interval has no frame


def test_a_paper_run_from_its_csv(paper_csv, tmp_path):
    out = tmp_path / "test2.gif"
    a = an.animate(paper_csv, out, fps=10, speed=1.0)
    n = an.frame_count(DURATION, 10, 1.0)
    assert a.frames == n == 21
    assert opened(out) == (n, (480, a.height), n * 100)
    assert a.height == an.frame_size(an.read_csv(paper_csv), 480)[1] and a.height % 2 == 0
    assert an.read_csv(paper_csv).q_a is None  # no arm: the view from above alone
    # the frames show the nearest samples of t_0 + k speed / fps
    track = an.read_csv(paper_csv)
    np.testing.assert_allclose(track.t[an.frame_samples(track, 10, 1.0)], np.arange(n) * 0.1, atol=5e-4)


def test_a_skid_steer_run_from_its_result(skid_run, tmp_path):
    out = tmp_path / "skid.gif"
    a = an.animate(skid_run, out, fps=12, speed=2.0, width=360)
    n = an.frame_count(DURATION, 12, 2.0)
    assert a.frames == n == 13
    frames, size, ms = opened(out)
    assert (frames, size) == (n, (360, a.height)) and abs(ms - n * 1000 / 12) <= 5  # GIF's clock: 1/100 s
    assert skid_run.columns == SKID_CSV_COLUMNS


def test_a_mobile_manipulator_run_with_the_arms_side_view(tmp_path):
    from a4wd1_codegen.manipulator import run_manipulator

    res = run_manipulator(duration=DURATION)
    out = tmp_path / "manipulator.gif"
    a = an.animate(res, out, fps=10)
    track = an.track_of(res)
    assert track.q_a is not None and track.target is not None
    assert opened(out) == (21, (480, a.height), 2100)
    assert a.height == an.frame_size(track, 480)[1]
    # the arm's side view goes below the view from above: a taller frame than without the arm
    without = an.Track(track.t, track.G, track.theta, track.F, track.F_d, track.platform)
    assert a.height > an.frame_size(without, 480)[1] + 100


def test_a_manipulator_csv_with_the_arms_joints_draws_the_arm(tmp_path):
    """A CSV with the columns psi, alpha, beta, gamma (the manipulator's STATE names) is drawn
    with the arm, on the mobile manipulator's preset."""
    from a4wd1_codegen.manipulator import run_manipulator
    from a4wd1_codegen.whole_body import ManipulatorParams

    res = run_manipulator(duration=1.0)
    path = tmp_path / "mm.csv"
    cols = ["t", "x_G", "y_G", "theta", "psi", "alpha", "beta", "gamma", "x_F", "y_F", "x_d", "y_d"]
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(cols)
        for k in range(res.t.size):
            w.writerow([res.t[k], *res.x[k, :3], *res.x[k, 5:9], *res.F[k], *res.F_d[k]])
    track = an.read_csv(path)
    assert track.q_a is not None and isinstance(track.arm, type(ManipulatorParams.paper().arm))
    a = an.animate(path, tmp_path / "mm.gif", fps=5)
    assert opened(tmp_path / "mm.gif")[:2] == (6, (480, a.height))


def test_a_short_mcap_run_to_a_small_gif(tmp_path):
    """A run written by --mcap: the truth's pose on the rows /joint_states shows (100 Hz of a 1 kHz
    run), F and the reference from /tracking/*; the same frames as the run itself gives."""
    pytest.importorskip("mcap_ros2.decoder")
    res = simulate("test2", duration=1.0)
    path = tmp_path / "run.mcap"
    res.to_mcap(str(path))
    track = an.track_of(path)
    assert track.t.size == 101 and track.q_a is None and track.F_d is not None
    np.testing.assert_allclose(track.t, np.arange(101) * 0.01, atol=1e-9)
    np.testing.assert_array_equal(track.G, res.x[::10, :2])
    np.testing.assert_array_equal(track.F, res.y[::10])
    np.testing.assert_array_equal(track.F_d, res.y_d[::10])
    a = an.animate(path, tmp_path / "run.gif", fps=5, width=200)
    assert opened(tmp_path / "run.gif")[:2] == (an.frame_count(1.0, 5, 1.0), (200, a.height)) == (6, (200, a.height))
    r = cli("animate", str(path), "--out", str(tmp_path / "cli.gif"), "--fps", "4", "--width", "160")
    assert r.returncode == 0, r.stderr
    assert opened(tmp_path / "cli.gif")[0] == 5


def test_an_mcap_manipulator_run_draws_the_arm_and_a_bare_log_no_reference(tmp_path):
    """The arm's joints on /joint_states draw the arm (the mobile manipulator's preset); a log
    without /tracking/* draws F the point f_G ahead of G and no desired path."""
    pytest.importorskip("mcap_ros2.decoder")
    from a4wd1_codegen import logs
    from a4wd1_codegen.manipulator import GripperTask, run_manipulator
    from a4wd1_codegen.studies import manipulator_report as mr
    from a4wd1_codegen.whole_body import ManipulatorParams

    res = run_manipulator(GripperTask(), duration=0.5)
    path = mr.write_run_mcap(res, tmp_path / "mm.mcap", "moving, compensated")
    track = an.track_of(path)
    assert track.q_a is not None and isinstance(track.arm, type(ManipulatorParams.paper().arm))
    rows = np.searchsorted(res.t, track.t - track.t[0] + res.t[0] - 1e-12)
    np.testing.assert_array_equal(track.q_a, res.x[rows, 5:9])
    a = an.animate(path, tmp_path / "mm.gif", fps=4, width=160)
    assert opened(tmp_path / "mm.gif")[:2] == (3, (160, a.height))
    log = logs.read_log(path)
    bare = logs.write_mcap(logs.RobotLog(log.t, log.u, log.encoder, log.gyro, log.pose, log.pose_time, log.inputs,
                                         truth=log.truth), tmp_path / "bare.mcap")
    track = an.track_of(bare)
    assert track.F_d is None and track.q_a is None
    f_G = track.platform.f_G
    np.testing.assert_allclose(track.F, track.G + f_G * np.column_stack([np.cos(track.theta), np.sin(track.theta)]))
    an.animate(bare, tmp_path / "bare.gif", fps=4, width=160)
    with pytest.raises(InputError, match="neither the truth nor the estimate"):
        an.track_of(logs.write_mcap(logs.RobotLog(log.t, log.u, log.encoder, log.gyro, log.pose, log.pose_time,
                                                  log.inputs), tmp_path / "none.mcap"))


def test_simulate_animate_writes_the_gif(tmp_path):
    out = tmp_path / "run.gif"
    r = cli("simulate", "--scenario", "test2", "--duration", "1", "--animate", str(out))
    assert r.returncode == 0, r.stderr
    frames, (width, _), ms = opened(out)
    assert (frames, width) == (an.frame_count(1.0, 15, 1.0), 480) and abs(ms - frames * 1000 / 15) <= 5


def test_the_cli_animates_a_csv(paper_csv, tmp_path):
    out = tmp_path / "cli.gif"
    r = cli("animate", str(paper_csv), "--out", str(out), "--fps", "5", "--speed", "2")
    assert r.returncode == 0, r.stderr
    assert opened(out)[0] == an.frame_count(DURATION, 5, 2.0) == 6
    assert "6 frames" in r.stdout


def test_mp4_without_ffmpeg_is_one_line_before_any_work(tmp_path, monkeypatch, paper_csv):
    monkeypatch.setattr(an, "ffmpeg_available", lambda: False)
    with pytest.raises(InputError, match=r"MP4 needs ffmpeg, which is not installed"):
        an.animate(tmp_path / "missing.csv", tmp_path / "run.mp4")  # the output is checked first
    # the command line, with no ffmpeg on the PATH: exit 2, one line, nothing simulated or written
    env = {**os.environ, "A4WD1_FFMPEG": str(tmp_path / "no-ffmpeg")}
    r = cli("simulate", "--scenario", "test2", "--csv", str(tmp_path / "x.csv"), "--animate", str(tmp_path / "run.mp4"),
            env=env)
    assert r.returncode == 2 and "ffmpeg" in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert not (tmp_path / "x.csv").exists()
    r = cli("animate", str(paper_csv), "--out", str(tmp_path / "run.mp4"), env=env)
    assert r.returncode == 2 and r.stderr.startswith("a4wd1: error: cannot write") and "ffmpeg" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and not (tmp_path / "run.mp4").exists()


def test_a_csv_without_the_columns_names_them(tmp_path, paper_csv):
    bad = tmp_path / "bad.csv"
    with open(paper_csv) as src:
        rows = list(csv.reader(src))[:50]
    keep = [i for i, c in enumerate(rows[0]) if c not in ("x_d", "y_d")]
    with open(bad, "w", newline="") as f:
        csv.writer(f).writerows([[r[i] for i in keep] for r in rows])
    with pytest.raises(InputError, match=r"lacks the columns x_d, y_d") as e:
        an.animate(bad, tmp_path / "bad.gif")
    assert "\n" not in str(e.value)
    r = cli("animate", str(bad), "--out", str(tmp_path / "bad.gif"))
    assert r.returncode == 2 and "x_d, y_d" in r.stderr and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and not (tmp_path / "bad.gif").exists()
    # three of the arm's joints are not an arm
    part = tmp_path / "part.csv"
    part.write_text(",".join(CSV_COLUMNS + ("psi", "alpha", "beta")) + "\n")
    with pytest.raises(InputError, match="lacks gamma"):
        an.read_csv(part)


@pytest.mark.parametrize("kw, rule", [({"fps": 0}, "fps = 0"), ({"fps": 7.5}, "whole number"), ({"speed": 0}, "speed"),
                                      ({"width": 100}, "width"), ({"width": 480.5}, "whole number")])
def test_bad_settings_are_named(paper_csv, tmp_path, kw, rule):
    with pytest.raises(InputError, match=rule):
        an.animate(paper_csv, tmp_path / "x.gif", **kw)


def test_other_file_types_are_refused(paper_csv, tmp_path):
    with pytest.raises(InputError, match=r"unknown file type '.avi'; use one of .gif, .mp4"):
        an.animate(paper_csv, tmp_path / "x.avi")
    with pytest.raises(InputError, match="SimResult or a ManipulatorResult"):
        an.animate(42, tmp_path / "x.gif")


def test_mp4_where_ffmpeg_is_installed(skid_run, tmp_path):
    a = an.animate(skid_run, tmp_path / "run.mp4", fps=10)
    assert a.path.stat().st_size > 1000 and a.frames == an.frame_count(DURATION, 10, 1.0)


HEAD, ZEROS = ",".join(CSV_COLUMNS) + "\n", ",".join(["0"] * 16) + "\n"


@pytest.mark.parametrize("text, rule", [
    ("", "is empty"),
    (HEAD + ZEROS, "has 1 sample"),
    (HEAD + ZEROS + "1," + ",".join(["x"] * 15) + "\n", "line 3: a value is not a number"),
    (HEAD + ZEROS + "1,0,0\n", "line 3: 3 values for 16 columns"),
    (HEAD + ZEROS + ZEROS, "finite and increasing"),
])
def test_a_bad_csv_is_one_line(tmp_path, text, rule):
    path = tmp_path / "run.csv"
    path.write_text(text)
    with pytest.raises(InputError, match=rule) as e:
        an.animate(path, tmp_path / "x.gif")
    assert "\n" not in str(e.value) and not (tmp_path / "x.gif").exists()


# --- validate --animate and manipulator --animate: one representative run each ----------------------

def test_validate_animates_the_skid_steer_controller_on_mujoco(tmp_path, monkeypatch, capsys):
    """``a4wd1 validate --animate`` draws the skid-steer controller on the MuJoCo robot (the first
    floor, the first path), not the generated model's run beside it. The validation is one short
    MuJoCo run here (3.2 s: the criteria need samples after 3 s), and a copy of it standing for the
    generated model's; the command line's own work is unchanged."""
    import dataclasses

    import a4wd1_codegen.cli as cli_mod
    from a4wd1_codegen.studies import validate as val

    mu, T = 0.6, 3.2
    run = val.track(val.robot("MuJoCo", mu), "skid_steer", mu, "MuJoCo", duration=T)
    tracks = [dataclasses.replace(run, robot="skid_steer"), run]  # the generated model's run first: not the one drawn
    v = val.Validation((), {}, {}, {}, tracks, [], 0.0)
    assert v.representative() is tracks[1]
    track = v.animation_track()
    np.testing.assert_array_equal(track.G, tracks[1].x[:, :2])
    assert track.platform.mu == mu
    seen = []
    monkeypatch.setattr(cli_mod, "write_validation", lambda *a, **k: seen.append(a) or v)
    out = tmp_path / "validate.gif"
    code = cli_mod.main(["validate", "--out", str(tmp_path / "v"), "--mu", "0.6", "--quiet", "--animate", str(out)])
    assert seen and code in (0, 1)  # 1: the short runs' criteria (printed) are not the point here
    frames, (width, _), _ = opened(out)
    assert (frames, width) == (an.frame_count(T, 15, 1.0), 480) == (49, 480)
    assert f"{out}: the skid-steer controller on MuJoCo at mu = 0.6, 49 frames" in capsys.readouterr().out


def test_manipulator_animates_its_main_run(tmp_path, monkeypatch, capsys):
    import a4wd1_codegen.cli as cli_mod
    from a4wd1_codegen.manipulator import run_manipulator
    from a4wd1_codegen.studies.manipulator_report import MAIN_RUN

    res = run_manipulator(duration=1.0)
    monkeypatch.setattr(cli_mod, "write_report", lambda *a, **k: {"arm still": run_manipulator(duration=0.2), MAIN_RUN: res})
    out = tmp_path / "mm.gif"
    assert cli_mod.main(["manipulator", "--out", str(tmp_path / "m"), "--no-mujoco", "--animate", str(out)]) == 0
    frames, (width, height), _ = opened(out)
    assert (frames, width) == (an.frame_count(1.0, 15, 1.0), 480)
    assert height == an.frame_size(an.track_of(res), 480)[1]  # the arm's side view: the main run, not the still one
    assert f"the run {MAIN_RUN!r}, {frames} frames" in capsys.readouterr().out


@pytest.mark.parametrize("command, work", [(["validate", "--quiet"], "write_validation"),
                                           (["manipulator", "--no-mujoco"], "write_report")])
def test_validate_and_manipulator_check_the_animation_before_any_work(tmp_path, monkeypatch, capsys, command, work):
    import a4wd1_codegen.cli as cli_mod

    started = []
    monkeypatch.setattr(cli_mod, work, lambda *a, **k: started.append(work))
    monkeypatch.setattr(an, "ffmpeg_available", lambda: False)
    base = [*command, "--out", str(tmp_path / "o")]
    assert cli_mod.main([*base, "--animate", str(tmp_path / "run.mp4")]) == 2
    err = capsys.readouterr().err
    assert "MP4 needs ffmpeg" in err and len(err.strip().splitlines()) == 1
    assert cli_mod.main([*base, "--animate", str(tmp_path / "run.avi")]) == 2
    assert "unknown file type '.avi'" in capsys.readouterr().err
    assert cli_mod.main([*base, "--animate", str(tmp_path / "no" / "dir" / "run.gif")]) == 2
    assert started == [] and not (tmp_path / "o").exists()
