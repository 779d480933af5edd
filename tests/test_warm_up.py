"""The split cold compile (icepd.driver.warm_up): a warm-up in one process leaves only the
force kernel to compile in the run's process, for the run's exact argument types."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import icepd
from icepd.driver.warm_up import ZeroForceField, needs_warm_up, run_kernels
from icepd.model import build_model
from icepd.solvers.explicit import solve_dynamic

ROOT = Path(__file__).resolve().parents[1]
SMALL = ["grid.nx=30", "grid.ny=30", "solver.steps=20"]

RUN_SIDE = """
import sys, time
import icepd
from icepd.kernels.jit_time import compiled_kernels, start_recording
from icepd.model import build_model
from icepd.driver.warm_up import compile_force_kernel
start_recording()
case = icepd.load_case(sys.argv[1], sys.argv[2:])
t0 = time.perf_counter()
model = build_model(case)
t1 = time.perf_counter()
compile_force_kernel(case, model)
t2 = time.perf_counter()
icepd.run(case, out=None, model=model)
print(compiled_kernels(t0, t1), compiled_kernels(t1, t2), compiled_kernels(t2))
"""


@pytest.mark.parametrize("extra", [[], ["solver.precision=float32", "solver.kinematics=linear"]])
def test_warm_up_leaves_only_the_force_kernel(tmp_path, extra):
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"))
    args = [str(ROOT / "cases" / "fracture.toml"), *SMALL, *extra]
    warm = subprocess.run(
        [
            sys.executable,
            "-c",
            "import sys, icepd; from icepd.driver.warm_up import warm_up; "
            "print(warm_up(icepd.load_case(sys.argv[1], sys.argv[2:])))",
            *args,
        ],
        env=env,
        capture_output=True,
        text=True,
        check=True,
    )
    assert "compiled" in warm.stdout
    out = subprocess.run([sys.executable, "-c", RUN_SIDE, *args], env=env, capture_output=True, text=True, check=True)
    in_build, in_force, in_run = map(int, out.stdout.split())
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


def test_needs_warm_up_only_for_dynamic_runs():
    static = icepd.load_case(ROOT / "cases" / "uniaxial.toml")
    assert not needs_warm_up(static)
    dynamic = icepd.load_case(ROOT / "cases" / "fracture.toml", SMALL)
    from icepd.kernels.cache import has_current_entry

    assert len(run_kernels(dynamic)) >= 5
    assert needs_warm_up(dynamic) == (not all(has_current_entry(k) for k in run_kernels(dynamic)))
    assert not needs_warm_up(icepd.load_case(ROOT / "cases" / "ice_cylinder.toml"))  # indenters: not split
    big = icepd.load_case(ROOT / "cases" / "fracture.toml", ["grid.nx=6000", "grid.ny=6000"])
    assert not needs_warm_up(big)  # not built twice
