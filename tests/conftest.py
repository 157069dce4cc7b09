"""Shared fixtures: the derivation, the loaded backends and seeded random samples."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from a4wd1_codegen import Params, load

# the suite's tools (the mutation harness, the hostile cases, the CasADi-compatibility script)
sys.path.insert(0, str(Path(__file__).resolve().parent / "tools"))

N_SAMPLES = 200


@pytest.fixture(scope="session")
def D():
    from derive.models import derive

    return derive("paper")


@pytest.fixture(scope="session")
def vm():
    return load("casadi")


@pytest.fixture(scope="session")
def cfn():
    return load("c")


def random_params(rng: np.random.Generator) -> np.ndarray:
    """A physical parameter set: the paper preset scaled by 0.5..1.5, f_G of either sign."""
    base = Params.paper().as_vector()
    p = base * rng.uniform(0.5, 1.5, size=base.size)
    p[2] *= rng.choice([-1.0, 1.0])
    return Params.from_vector(p).as_vector()  # validated


@pytest.fixture(scope="session")
def samples():
    """N_SAMPLES seeded random (q, qdot, delta, tau, v, p) tuples."""
    rng = np.random.default_rng(20141211)
    out = []
    for _ in range(N_SAMPLES):
        q = np.concatenate([rng.uniform(-2, 2, 2), rng.uniform(-30, 30, 2)])
        out.append({
            "q": q,
            "qdot": rng.uniform(-3, 3, 4),
            "delta": rng.uniform(-10, 10, 2),
            "tau": rng.uniform(-1, 1, 2),
            "v": rng.uniform(-2, 2, 2),
            "p": random_params(rng),
        })
    return out
