"""The split cold compile (icepd.driver.warm_up): a warm-up in one process leaves only the
force kernel to compile in the run's process, for the run's exact argument types.  What the
cache holds is checked in processes of their own on an empty cache (``NUMBA_CACHE_DIR``):
in this one other tests may have compiled every kernel already."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import icepd
from icepd.driver.warm_up import ZeroForceField
from icepd.model import build_model
from icepd.solvers.explicit import solve_dynamic

ROOT = Path(__file__).resolve().parents[1]
SMALL = ["grid.nx=30", "grid.ny=30", "solver.steps=20"]

RUN_SIDE = """
import sys, time
import icepd
from icepd.kernels.jit_time import compiled_kernels, start_recording
from icepd.model import build_model
from icepd.driver.warm_up import compile_force_kernel, needs_warm_up
start_recording()
case = icepd.load_case(sys.argv[1], sys.argv[2:])
t0 = time.perf_counter()
model = build_model(case)
t1 = time.perf_counter()
compile_force_kernel(case, model)
t2 = time.perf_counter()
icepd.run(case, out=None, model=model)
print(compiled_kernels(t0, t1), compiled_kernels(t1, t2), compiled_kernels(t2), needs_warm_up(case))
"""


WARM_SIDE = """
import sys, icepd
from icepd.driver.warm_up import needs_warm_up, warm_up
cases = icepd.load_case(sys.argv[1].replace("fracture", "uniaxial")), icepd.load_case(
    sys.argv[1].replace("fracture", "ice_cylinder")), icepd.load_case(sys.argv[1], ["grid.nx=6000", "grid.ny=6000"])
print(*map(needs_warm_up, cases))
case = icepd.load_case(sys.argv[1], sys.argv[2:])
print(needs_warm_up(case))
print(warm_up(case))
print(needs_warm_up(case))
"""


@pytest.mark.parametrize("extra", [[], ["solver.precision=float32", "solver.kinematics=linear"]])
def test_warm_up_leaves_only_the_force_kernel(tmp_path, extra):
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"))
    args = [str(ROOT / "cases" / "fracture.toml"), *SMALL, *extra]
    warm = subprocess.run(
        [
            sys.executable,
            "-c",
            WARM_SIDE,
            *args,
        ],
        env=env,
        capture_output=True,
        text=True,
        check=True,
    )
    others, cold, done, after = warm.stdout.splitlines()
    assert others == "False False False"  # on an empty cache: static, indenters and too large, never
    assert cold == "True"  # an empty cache needs the warm-up ...
    assert "compiled" in done
    assert after == "True"  # ... and still does after it: the force kernel is left for the run
    out = subprocess.run([sys.executable, "-c", RUN_SIDE, *args], env=env, capture_output=True, text=True, check=True)
    *counts, needed = out.stdout.split()
    in_build, in_force, in_run = map(int, counts)
    assert needed == "False"  # everything the run calls is cached now: no warm-up for the next run
    assert in_build == 0  # the model build's kernel came from the warm-up's cache
    assert in_force >= 1  # the force kernel compiles here ...
    assert in_run == 0  # ... and everything else the run calls was compiled by the warm-up


def test_zero_force_field_changes_nothing():
    case = icepd.load_case(ROOT / "cases" / "fracture.toml", SMALL)
    model = build_model(case)
    code = model.bonds.code.copy()
    res = solve_dynamic(model, dt=case.solver.dt, steps=4, history_every=1, force_field=ZeroForceField)
    assert np.array_equal(model.bonds.code, code)
    assert np.all(res.history["elastic_energy"] == 0.0)
    # no internal force: free nodes keep the zero velocity they start with
    free = model.loads.free & ~model.loads.driven
    assert np.all(res.v[free] == 0.0)
    single = ZeroForceField(model, linear=False, breaking=True, precision="float32")
    single.evaluate(np.ones((2,) + model.lattice.shape))  # the run's float32 arrays, zero forces
    assert single.force.dtype == np.float32 and not single.force.any()
