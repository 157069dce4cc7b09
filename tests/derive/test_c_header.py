"""The generated C describes itself: an include guard, and before each function its inputs and
outputs in order with their sizes and meaning; a program written from that documentation alone
runs the closed loop as the runtime does. The manifest's ``c_work`` is the C's own work sizes."""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

import a4wd1_codegen as a4
from a4wd1_codegen.artifacts import generated_dir, manifest
from a4wd1_codegen.engine import step_inputs
from a4wd1_codegen.plan import initial_state

HERE = Path(__file__).resolve().parent


def test_every_header_has_a_guard_and_documents_every_function():
    man = manifest()
    for group in [*man["models"].values(), *man["components"].values()]:
        header = (generated_dir() / group["c_header"]).read_text()
        guard = re.search(r"#ifndef (\w+)\n#define \1\n", header)
        assert guard and header.rstrip().endswith(f"#endif /* {guard.group(1)} */")
        for meta in group["functions"].values():
            symbol = meta["c_symbol"]
            doc = header[:header.index(f"int {symbol}(const casadi_real** arg")].rsplit("/*", 1)[1]
            assert doc.lstrip(" \n*").startswith(f"{symbol}: ")
            for i, item in enumerate(meta["inputs"]):
                assert f"in  {i}  {item['name']} [" in doc, (symbol, item["name"])
            for j, item in enumerate(meta["outputs"]):
                assert f"out {j}  {item['name']} [" in doc, (symbol, item["name"])
            for key, value in meta["c_work"].items():
                assert f"#define {symbol}_{key.upper()} {value}\n" in header


@pytest.mark.skipif(shutil.which("cc") is None, reason="no C compiler")
def test_a_program_from_the_header_alone_runs_the_closed_loop(tmp_path):
    entry = manifest()["models"]["paper"]
    c_dir = generated_dir() / Path(entry["c_source"]).parent
    exe = tmp_path / "loop"
    build = subprocess.run(["cc", "-std=c99", "-O1", "-Wall", "-I", str(c_dir), str(HERE / "c" / "closed_loop_from_header.c"),
                            str(generated_dir() / entry["c_source"]), "-o", str(exe), "-lm"], capture_output=True, text=True)
    assert build.returncode == 0, build.stderr
    scn, h, n = a4.SCENARIOS["test2"], 1e-3, 3000
    plant = scn.plant_params()
    xi0 = initial_state(scn, plant)
    REF, ETA = step_inputs(scn, 0.0, h, n)
    def row(values) -> str:
        return " ".join(f"{float(v):.17g}" for v in values)

    lines = [f"{h:.17g} {n}", row(xi0), row(scn.gains.as_vector()), row(plant.as_vector())]
    lines += [row(np.concatenate([REF[k], ETA[k]])) for k in range(n)]
    run = subprocess.run([str(exe)], input="\n".join(lines) + "\n", capture_output=True, text=True, timeout=60)
    assert run.returncode == 0, run.stderr
    got = np.array([float(v) for v in run.stdout.split()])
    res = a4.simulate(scn, duration=n * h, dt=h, backend="casadi")
    np.testing.assert_allclose(got[:6], res.x[-1], rtol=0, atol=1e-9)
    assert np.linalg.norm(got[:2] - xi0[:2]) > 0.1  # the robot went somewhere
