"""The MCAP writer's cost on two real runs (the figures of ``docs/logs.md``):

    python -m benchmarks.mcap_write

a closed-loop track as ``a4wd1 simulate`` and ``a4wd1 validate`` write it (Test 2, 20 s at 1 kHz,
torques, the truth, F) and a mobile manipulator run as ``a4wd1 manipulator`` writes it (6 s of
RK4 steps, the arm's joints); each written with the standard topics at 100 Hz (the default) and at
every row. Prints the seconds, the microseconds per row and the file's size.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

from a4wd1_codegen import mcap_logs
from a4wd1_codegen.logs import Tracking
from a4wd1_codegen.manipulator import GripperTask, run_manipulator
from a4wd1_codegen.simulate import simulate
from a4wd1_codegen.studies import manipulator_report as mr


def main() -> None:
    res = simulate("test2", duration=20.0)
    log = res.robot_log()
    runs = [("simulate test2, 20 s at 1 kHz", log, Tracking(res.y[:log.n], res.y_d[:log.n]), None)]
    m = run_manipulator(GripperTask(), duration=6.0)
    log, joints = mr.robot_log(m, "moving, compensated")
    runs.append(("manipulator moving, compensated, 6 s", log, Tracking(m.F[:log.n], m.F_d[:log.n]), joints))
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "run.mcap"
        for name, log, tracking, joints in runs:
            print(f"{name}: {log.n} rows")
            for label, rate in (("100 Hz", mcap_logs.RATE), ("every row", None)):
                best = min(_timed(log, path, tracking, joints, rate) for _ in range(3))
                print(f"  {label}: {best:.2f} s, {best / log.n * 1e6:.1f} us/row, {path.stat().st_size / 1e6:.1f} MB")


def _timed(*args) -> float:
    t0 = time.perf_counter()
    mcap_logs.write(*args)
    return time.perf_counter() - t0


if __name__ == "__main__":
    main()
