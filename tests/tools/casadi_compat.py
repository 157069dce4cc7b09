"""What works under a CasADi older than the pinned one: run it with that CasADi first on the path.

    pip install --no-deps --target /tmp/casadi37 'casadi==3.7.2'
    PYTHONPATH=/tmp/casadi37 python tests/tools/casadi_compat.py

The ``.casadi`` files must be refused with an error that names both versions and the way out,
and the compiled C must load through ``casadi.external``, evaluate, give exact Jacobians and run
a simulation (the derivatives' C is generated on first use with the pinned CasADi, which
``tests/runtime/test_c_artifacts.py`` has done in the same cache before it runs this). Prints one JSON
line of values that ``tests/runtime/test_c_artifacts.py`` compares with
the pinned CasADi's; exits 1 with a message when anything is off.
"""

from __future__ import annotations

import json
import sys

import casadi as ca
import numpy as np

import a4wd1_codegen as a4
from a4wd1_codegen.registry import params_class


def main() -> int:
    out: dict = {"casadi": ca.__version__}
    try:
        a4.load("casadi")
    except a4.StaleArtifactError as exc:
        out["refusal"] = str(exc)
    else:
        out["refusal"] = None
    for model in ("paper", "skid_steer"):
        F = a4.load("c", model=model, derivatives=True)
        p = params_class(model).paper().as_vector()
        n = F.forward_dynamics.size1_in(0)
        x = np.linspace(0.1, 0.9, n)
        tau = np.array([0.05, -0.02])
        J = F.forward_dynamics.jacobian()
        if J.class_name() != "External":
            print(f"{model}: the Jacobian is not the generated one but {J.class_name()}", file=sys.stderr)
            return 1
        jx = np.asarray(J(x, tau, p, np.zeros(n))[0])
        out[model] = {"xdot": np.asarray(F.forward_dynamics(x, tau, p)).ravel().tolist(), "jac_x": jx.tolist()}
    res = a4.simulate("test2", duration=1.0, backend="c")
    out["test2_final_e"] = res.e[-1].tolist()
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
