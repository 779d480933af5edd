"""The optimised kernels and solver loops against the plain NumPy reference; the benchmark runs.

No timing assertions: these check that the fast paths compute the same thing.
"""

import copy
import json
from pathlib import Path

import numba
import numpy as np
import pytest

from conftest import PULLED, UNIAXIAL, make_case
from icepd.case import case_from_dict, load_case
from icepd.cli import main
from icepd.kernels import dispatch, numba_threads
from icepd.kernels.bond_force import gather_forces, pair_forces
from icepd.kernels.reference import bond_forces_numpy
from icepd.model import build_model
from icepd.model.bonds import damage
from icepd.solvers import ForceField, solve_dynamic, solve_static
from icepd.solvers.adr import fictitious_density
from icepd.solvers.forces import codes_symmetric

FRACTURE = Path(__file__).resolve().parents[1] / "cases" / "fracture.toml"
S0 = 1.5e-3  # critical stretch for the kernel tests: some, not all, bonds break


def fracture_model(n=24):
    return build_model(load_case(FRACTURE, [f"grid.nx={n}", f"grid.ny={n}"]))


def random_state(model, seed=1, scale=1.5e-3):
    rng = np.random.default_rng(seed)
    return rng.normal(scale=scale * model.lattice.stencil.dx, size=(2,) + model.lattice.shape)


def tables(model, s0):
    ff = ForceField(model, linear=False, breaking=True)
    s0_table = model.bonds.s0_table.copy()
    s0_table[1:] = np.minimum(s0_table[1:], s0)  # no-fail bonds (inf) stay unbreakable
    return ff, s0_table


def run_reference(model, u, linear, s0_table, ff, code=None):
    ny, nx = model.lattice.shape
    code = (model.bonds.initial_code if code is None else code).copy()
    fx, fy = np.zeros((ny, nx)), np.zeros((ny, nx))
    e, eb, nb = np.zeros(ny), np.zeros(ny), np.zeros(ny, dtype=np.int64)
    bond_forces_numpy(
        u[0],
        u[1],
        code,
        ff.c_table,
        s0_table,
        ff.di,
        ff.dj,
        ff.xi_x,
        ff.xi_y,
        ff.xi_len,
        ff.weight_volume,
        linear,
        fx,
        fy,
        e,
        eb,
        nb,
    )
    return fx, fy, code, e, eb, nb


def run_kernel(kernel, model, u, linear, s0_table, ff, energy=True):
    ny, nx = model.lattice.shape
    code = model.bonds.initial_code.copy()
    fx, fy, escr = np.zeros((ny, nx)), np.zeros((ny, nx)), np.zeros((ny, nx))
    e, eb, nb = np.zeros(ny), np.zeros(ny), np.zeros(ny, dtype=np.int64)
    common = (u[0], u[1], code, ff.c_table, s0_table, ff.di, ff.dj, ff.xi_x, ff.xi_y, ff.xi_len, ff.weight_volume)
    if kernel == "pair":
        pair_forces(
            *common[:5],
            None,  # brittle bonds
            *common[5:],
            ff.half,
            ff.opposite,
            linear,
            energy,
            fx,
            fy,
            escr,
            np.zeros((ny, nx)),
            np.zeros((ny, nx)),
            np.zeros((ny, nx), dtype=np.uint8),
            e,
            eb,
            nb,
        )
    else:
        gather_forces(*common, linear, energy, fx, fy, escr, e, eb, nb)
    return fx, fy, code, e, eb, nb


def assert_forces_close(fx, fy, rfx, rfy):
    scale = max(np.abs(rfx).max(), np.abs(rfy).max())
    for a, b in ((fx, rfx), (fy, rfy)):
        assert np.allclose(a, b, rtol=1e-12, atol=1e-12 * scale)


@pytest.mark.parametrize("linear", [False, True])
@pytest.mark.parametrize("kernel", ["pair", "gather"])
def test_kernels_match_numpy_reference_with_breaking(kernel, linear):
    """Forces to 1e-12, the same broken bonds (bit for bit), energies, on a polycrystal with 21 bond classes."""
    model = fracture_model()
    ff, s0_table = tables(model, S0)
    assert ff.kernel == "pair" and len(model.bonds.c_table) > 5
    u = random_state(model)
    fx, fy, code, e, eb, nb = run_kernel(kernel, model, u, linear, s0_table, ff)
    rfx, rfy, rcode, re, reb, rnb = run_reference(model, u, linear, s0_table, ff)
    assert 0 < rnb.sum() < 0.5 * np.count_nonzero(model.bonds.initial_code)  # some, not all, bonds broke
    assert np.array_equal(code, rcode)
    assert nb.sum() == rnb.sum()
    assert_forces_close(fx, fy, rfx, rfy)
    assert e.sum() == pytest.approx(re.sum(), rel=1e-12) and eb.sum() == pytest.approx(reb.sum(), rel=1e-12)
    if kernel == "gather":  # same per-row definition as the reference
        assert np.array_equal(nb, rnb)
        assert np.allclose(e, re, rtol=1e-12) and np.allclose(eb, reb, rtol=1e-12)
    lat = model.lattice
    assert np.array_equal(damage(lat, model.bonds, code), damage(lat, model.bonds, rcode))
    assert codes_symmetric(code, lat.stencil)  # both copies of each bond broke together


def test_fast_damage_equals_bonds_damage():
    from icepd.kernels.bond_state import damage as fast_damage

    model = fracture_model(30)
    rng = np.random.default_rng(3)
    model.bonds.code[rng.random(model.bonds.code.shape) < 0.05] = 0
    assert np.array_equal(fast_damage(model.lattice, model.bonds), damage(model.lattice, model.bonds))


def test_energy_can_be_skipped_without_changing_forces_or_breaks():
    model = fracture_model()
    ff, s0_table = tables(model, S0)
    u = random_state(model, seed=2)
    with_e = run_kernel("pair", model, u, False, s0_table, ff, energy=True)
    without = run_kernel("pair", model, u, False, s0_table, ff, energy=False)
    for a, b in zip(with_e[:3], without[:3]):
        assert np.array_equal(a, b)
    assert np.array_equal(with_e[4], without[4]) and not without[3].any()


def test_forcefield_uses_gather_kernel_for_asymmetric_codes():
    model = fracture_model(16)
    code = model.bonds.code
    iy, ix = np.argwhere(code[0] != 0)[0]
    code[0, iy, ix] = 0  # break one copy only
    before = code.copy()
    ff = ForceField(model, linear=False, breaking=True)
    assert ff.kernel == "gather"
    u = random_state(model)
    f = ff(u).force
    rf = run_reference(model, u, False, ff.s0_table, ff, code=before)
    assert_forces_close(f[0], f[1], rf[0], rf[1])
    assert np.array_equal(code, rf[2])


@pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2, reason="needs two numba threads")
def test_results_do_not_depend_on_thread_count():
    model = fracture_model(40)
    ff, s0_table = tables(model, S0)
    u = random_state(model)
    outs = []
    for n in (1, 2):
        with numba_threads(n):
            assert numba.get_num_threads() == n
            outs.append(run_kernel("pair", model, u, False, s0_table, ff))
    for a, b in zip(*outs):
        assert np.array_equal(a, b)


def reference_dynamic(model, dt, steps, linear, history_every):
    """The original NumPy velocity Verlet loop with the NumPy kernel (energy bookkeeping included)."""
    loads = model.loads
    free, driven, volume, rho = loads.free, loads.driven, model.lattice.volume, model.density
    ny, nx = model.lattice.shape
    ff = ForceField(model, linear=linear, breaking=True)
    code = model.bonds.initial_code.copy()
    u = np.zeros((2, ny, nx))
    v = np.where(driven, loads.velocity, 0.0)
    body = np.where(free, loads.body_force, 0.0)
    f = np.zeros((2, ny, nx))
    rows = [np.zeros(ny), np.zeros(ny), np.zeros(ny, dtype=np.int64)]

    def force():
        bond_forces_numpy(
            u[0],
            u[1],
            code,
            ff.c_table,
            ff.s0_table,
            ff.di,
            ff.dj,
            ff.xi_x,
            ff.xi_y,
            ff.xi_len,
            ff.weight_volume,
            linear,
            f[0],
            f[1],
            *rows,
        )
        return rows[0].sum() * volume, rows[1].sum() * volume, int(rows[2].sum()) // 2

    elastic, dissipated, broken = force()
    acc = np.where(free, (f + body) / rho, 0.0)
    kinetic = 0.5 * rho * volume * np.sum(np.where(free, v * v, 0))
    work, hist = (
        0.0,
        {
            "elastic_energy": [elastic],
            "kinetic_energy": [kinetic],
            "external_work": [0.0],
            "dissipated_energy": [dissipated],
            "broken_bonds": [broken],
        },
    )
    for step in range(1, steps + 1):
        v += 0.5 * dt * acc
        du = dt * v
        u += du
        p_old = np.sum(np.where(driven, f * du, 0.0))
        work += volume * np.sum(body * du)
        elastic, diss, nb = force()
        work -= 0.5 * volume * (p_old + np.sum(np.where(driven, f * du, 0.0)))
        dissipated += diss
        broken += nb
        acc = np.where(free, (f + body) / rho, 0.0)
        v += 0.5 * dt * acc
        if step % history_every == 0 or step == steps:
            for key, val in (
                ("elastic_energy", elastic),
                ("external_work", work),
                ("dissipated_energy", dissipated),
                ("broken_bonds", broken),
                ("kinetic_energy", 0.5 * rho * volume * np.sum(np.where(free, v * v, 0))),
            ):
                hist[key].append(val)
    return u, v, code, {k: np.asarray(x) for k, x in hist.items()}


@pytest.mark.parametrize("linear", [False, True])
def test_dynamic_solver_matches_numpy_verlet_with_breaking(linear):
    """The fused Verlet loop gives the original NumPy loop's state, breaks and energy history."""
    data = copy.deepcopy(PULLED)
    data["bc"][0]["value"], data["bc"][1]["value"] = -8.0, 8.0  # pulled hard: bonds break within 120 steps
    data["grid"].update(nx=24, ny=24)
    data["material"]["critical_stretch"] = 4e-4
    data["solver"]["breaking"] = True
    case = case_from_dict(data)
    model = build_model(case)
    steps, every = 120, 10
    res = solve_dynamic(model, dt=2e-9, steps=steps, linear=linear, breaking=True, history_every=every, quiet=True)
    ru, rv, rcode, rh = reference_dynamic(model, 2e-9, steps, linear, every)
    assert res.history["broken_bonds"][-1] > 0
    assert np.array_equal(model.bonds.code, rcode)
    assert np.array_equal(res.history["broken_bonds"], rh["broken_bonds"])
    assert np.allclose(res.u, ru, rtol=1e-9, atol=1e-9 * np.abs(ru).max())
    assert np.allclose(res.v, rv, rtol=1e-9, atol=1e-9 * np.abs(rv).max())
    for key in ("elastic_energy", "kinetic_energy", "external_work", "dissipated_energy"):
        scale = np.abs(rh[key]).max()
        assert np.allclose(res.history[key], rh[key], rtol=1e-9, atol=1e-9 * scale), key


def reference_adr(model, linear, iterations, tolerance=0.0):
    """The original NumPy ADR loop; stops early once the residual is below ``tolerance``."""
    loads = model.loads
    free = loads.free
    body = np.where(free, loads.body_force, 0.0)
    lam = fictitious_density(model)
    ff = ForceField(model, linear=linear, breaking=False)
    u = np.zeros((2,) + model.lattice.shape)
    f_old = np.where(free, ff(u).force + body, 0.0)
    v = np.where(free, 0.5 * f_old / lam, 0.0)
    u += v
    for _ in range(iterations):
        f_new = (ff(u).force + body) * free
        with np.errstate(divide="ignore", invalid="ignore"):
            k_local = np.where(v != 0.0, -(f_new - f_old) / (lam * v), 0.0)
        num, den = float(np.sum(u * u * k_local)), float(np.sum(u * u))
        damping = min(2.0 * np.sqrt(num / den) if num > 0.0 and den > 0.0 else 0.0, 1.99)
        v *= 2.0 - damping
        v += 2.0 * f_new / lam
        v /= 2.0 + damping
        u += v
        f_old = f_new
        if float(np.linalg.norm(f_old)) < tolerance * float(np.linalg.norm(body)):
            break
    return u, float(np.linalg.norm(f_old)) / float(np.linalg.norm(body))


@pytest.mark.parametrize("linear", [True, False])
def test_static_solver_matches_numpy_adr(linear):
    """Same iterates as the original NumPy ADR loop while round-off has not grown (the adaptive
    damping amplifies it: after a few hundred iterations two summation orders of the *same* NumPy
    loop differ by 1e-4), and the same converged solution."""
    model = build_model(make_case(UNIAXIAL, **{"grid.nx": 24, "grid.ny": 24}))
    its = 60
    res = solve_static(model, linear=linear, tolerance=0.0, max_iterations=its, check_every=its, quiet=True)
    ru, r_res = reference_adr(model, linear, its)
    assert res.iterations == its
    assert np.allclose(res.u, ru, rtol=1e-9, atol=1e-9 * np.abs(ru).max())
    assert res.residual == pytest.approx(r_res, rel=1e-9)
    # converged, each on its own path (how many iterations that takes moves with round-off)
    res = solve_static(model, linear=linear, tolerance=1e-9, quiet=True)
    assert res.converged
    ru, r_res = reference_adr(model, linear, 20 * res.iterations, tolerance=1e-9)
    assert r_res < 1e-9
    assert np.abs(res.u - ru).max() < 1e-6 * np.abs(ru).max()


def test_small_problems_run_on_one_thread():
    model = fracture_model(16)
    assert model.bonds.directed_count < dispatch.PARALLEL_MIN_BONDS
    assert ForceField(model, linear=False, breaking=True).threads == 1


def test_bench_quick_json(capsys):
    assert main(["bench", "--quick", "--json"]) == 0
    recs = json.loads(capsys.readouterr().out)
    assert [r["n"] for r in recs] == [40, 60]
    for r in recs:
        for key in (
            "step_bond_updates_per_s",
            "adr_bond_updates_per_s",
            "numpy_bond_updates_per_s",
            "ms_per_step",
            "speedup_vs_numpy",
            "peak_rss_bytes",
        ):
            assert r[key] > 0, key
        assert r["peak_rss_source"] in ("VmHWM", "ru_maxrss")
        assert r["numpy_matches"] and r["numpy_max_rel_diff"] < 1e-12
        assert r["bonds"] == r["bond_pairs"] * 2
        assert r["ms_per_step"] == pytest.approx(r["bonds"] / r["step_bond_updates_per_s"] * 1e3)
        assert 1.0 <= r["bond_state_bytes_per_bond"] < 1.2  # one uint8 code per directed bond (+ edge slots)
        assert r["bytes_per_bond"] <= 16
        assert r["threads"] >= 1 and r["cores"] >= 1 and r["cpu"]


def test_bench_rejects_tiny_sizes(capsys):
    assert main(["bench", "--sizes", "4"]) == 2
    assert "at least" in capsys.readouterr().err


def test_float32_kernel_is_close_to_float64():
    model = fracture_model()
    u = random_state(model)
    ff64, s0_table = tables(model, S0)
    ff32 = ForceField(model, linear=False, breaking=True, precision="float32")
    assert ff32.force.dtype == np.float32
    ff64.s0_table[...] = s0_table
    ff32._tables32[1][...] = s0_table
    code0 = model.bonds.code.copy()
    r64 = ff64(u)
    f64, code64 = r64.force.copy(), model.bonds.code.copy()
    model.bonds.code[...] = code0
    r32 = ff32(u)
    scale = np.abs(f64).max()
    assert np.abs(ff32.force - f64).max() < 1e-5 * scale
    assert r32.broken == pytest.approx(r64.broken, rel=0.02) and r64.broken > 0
    assert np.count_nonzero(model.bonds.code != code64) <= 0.02 * np.count_nonzero(code64 != code0)
    assert r32.elastic_energy == pytest.approx(r64.elastic_energy, rel=1e-5)
    assert codes_symmetric(model.bonds.code, model.lattice.stencil)


@pytest.mark.parametrize("linear", [False, True])
def test_float32_solvers_track_float64(linear):
    model = build_model(make_case(PULLED))
    runs = [
        solve_dynamic(
            model, dt=2e-9, steps=300, linear=linear, breaking=False, history_every=50, quiet=True, precision=p
        )
        for p in ("float64", "float32")
    ]
    (u64, h64), (u32, h32) = ((r.u, r.history) for r in runs)
    assert np.abs(u32 - u64).max() < 1e-4 * np.abs(u64).max()
    balance = h32["kinetic_energy"] + h32["elastic_energy"] + h32["dissipated_energy"] - h32["external_work"]
    assert np.abs(balance).max() <= 0.005 * h32["elastic_energy"].max()
    # ADR in float32: its residual floor is ~3e-6 and it needs more iterations, but for the
    # residual it reaches its solution is as close to the exact one as the float64 solution.
    # (Compared per unit residual: each run stops at the first check below the tolerance, and
    # the residuals there differ by up to 2x between runs, and so do raw errors.)
    static = build_model(make_case(UNIAXIAL, **{"grid.nx": 24, "grid.ny": 24}))
    exact = solve_static(static, linear=linear, tolerance=1e-10, quiet=True).u
    s64, s32 = (
        solve_static(static, linear=linear, tolerance=1e-5, quiet=True, precision=p) for p in ("float64", "float32")
    )
    assert s32.converged
    err64, err32 = (np.abs(s.u - exact).max() / np.abs(exact).max() for s in (s64, s32))
    assert err32 / s32.residual < 2 * err64 / s64.residual


@pytest.mark.parametrize("linear", [True, False])
def test_fused_adr_sweep_equals_separate_passes(linear, monkeypatch):
    """One sweep per ADR iteration (update, forces, measure) gives the separate passes' result bit for bit."""
    import icepd.solvers.adr as adr
    from icepd.studies.bench_setup import with_traction

    loaded = with_traction(fracture_model(30))
    runs = []
    for fused in (True, False):
        monkeypatch.setattr(adr, "FUSED", fused)
        runs.append(solve_static(loaded, linear=linear, tolerance=0.0, max_iterations=60, check_every=20, quiet=True))
    assert np.array_equal(runs[0].u, runs[1].u) and np.any(runs[0].u != 0)
    assert np.array_equal(runs[0].history["residual"], runs[1].history["residual"])


STATUS = """Name:\tpython3
VmPeak:\t 1418380 kB
VmSize:\t 1383220 kB
VmHWM:\t  312544 kB
VmRSS:\t  301912 kB
"""


def test_vm_hwm_parser():
    from icepd.studies.bench_setup import vm_hwm_bytes

    assert vm_hwm_bytes(STATUS) == 312544 * 1024
    assert vm_hwm_bytes(STATUS.replace("VmHWM", "VmXXX")) is None  # no such line (not Linux): the caller falls back
    with pytest.raises(ValueError, match="VmHWM: unexpected unit"):
        vm_hwm_bytes("VmHWM:\t 12 MB\n")


@pytest.mark.skipif(not Path("/proc/self/status").is_file(), reason="VmHWM is Linux's")
def test_peak_memory_is_the_process_own_not_its_parents():
    """A benchmark started from a large process reports its own peak: ``ru_maxrss`` carries the
    parent's over the exec.  The parent here holds 300 MB more than the child ever touches
    (a Python with NumPy: about 30-60 MB)."""
    import subprocess
    import sys

    from icepd.studies.bench_setup import peak_rss

    big = np.ones(300 * 2**20 // 8)  # 300 MB, touched
    code = "from icepd.studies.bench_setup import peak_rss; print(*peak_rss())"
    child = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    parent, source = peak_rss()
    assert source == "VmHWM" and child[1] == "VmHWM"
    assert parent > big.nbytes and int(child[0]) < 200 * 2**20
