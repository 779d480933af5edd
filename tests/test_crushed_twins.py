"""Crushed bonds by twin class codes (``BondSet.crush_instead``): the force kernel reads a bond's
plastic stretch only for crushed bonds, in a scalar pass beside its vectorised loop
(docs/crushing.md, "Cost")."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from icepd.driver.runner import bond_classes
from icepd.kernels.bond_force import half_stencil
from icepd.model import build_model
from icepd.model.bonds import MAX_CLASSES, BondSet
from icepd.solvers.forces import ForceField, codes_symmetric
from test_crushing import FC, E, crushed_block, uniaxial_strain


def crushed_state():
    """The crushed block squeezed past -f_c/E along y (linear bonds): its bonds along y are crushed."""
    model = build_model(crushed_block())
    field = ForceField(model, linear=True, breaking=True)
    code0 = model.bonds.code.copy()
    _, _, crushed = field.evaluate(uniaxial_strain(model, -1.002 * FC / E))
    assert crushed > 0
    return model, field, code0


def test_crushed_bonds_get_their_class_twin_code():
    """Class cd's crushed bonds carry code cd + n on both copies; the twin rows of every class table
    are their class's, so a table looked up by code gives the class's values; the class list
    (``icepd info``) shows the n - 1 classes, not the twins."""
    model, _, code0 = crushed_state()
    b = model.bonds
    n = b.classes
    assert len(b.c_table) == 2 * n
    for table in (b.c_table, b.s0_table, b.kind_table, b.compress_table, b.residual_table):
        assert np.array_equal(table[n:], table[:n])
    crushed = b.plastic < 0
    assert np.array_equal(b.code, np.where(crushed, code0 + n, code0))
    assert np.array_equal(b.crushed(), b.code >= n)
    assert codes_symmetric(b.code, model.lattice.stencil)
    assert len(bond_classes(model)) == n - 1


def test_twin_codes_widen_a_full_uint8_code():
    """200 classes: their twins need more than uint8's 256 codes, so ``code`` becomes uint16 (values
    kept); past MAX_CLASSES / 2 classes crushing is refused, naming the count."""

    def bondset(classes: int, dtype) -> BondSet:
        code = (np.arange(24).reshape(2, 3, 4) % classes).astype(dtype)
        return BondSet(
            code,
            code.copy(),
            code != 0,
            np.zeros(code.shape, bool),
            np.arange(classes, dtype=float),
            np.full(classes, 1e-3),
            np.ones(classes, np.int8),
        )

    small = bondset(100, np.uint8)
    small.crush_instead(1e-4)
    assert small.code.dtype == np.uint8 and small.classes == 100
    wide = bondset(200, np.uint8)
    before = wide.code.copy()
    wide.crush_instead(1e-4)
    assert wide.code.dtype == np.uint16 and np.array_equal(wide.code, before)
    assert wide.classes == 200 and len(wide.c_table) == 400
    with pytest.raises(ValueError, match=str(MAX_CLASSES // 2 + 1)):
        bondset(MAX_CLASSES // 2 + 1, np.uint16).crush_instead(1e-4)


def numpy_linear_forces(model, u):
    """(2, NY, NX) linear bond force density (N/m^3) of the crushed bonds' law in NumPy: each pair of
    class c and stretch s carries c e w / |xi| along xi, e = s for an intact bond and
    min(max(s - p, -sr), 0) for a crushed one (p its plastic stretch, already updated)."""
    lat, st, b = model.lattice, model.lattice.stencil, model.bonds
    ny, nx = lat.shape
    f = np.zeros((2, ny, nx))
    n = b.classes
    for k in half_stencil(st.di, st.dj):
        di, dj = int(st.di[k]), int(st.dj[k])
        iy = slice(0, ny - dj)
        ix = slice(max(0, -di), min(nx, nx - di))
        jy = slice(dj, ny)
        jx = slice(max(0, di), min(nx, nx - di) + di)
        xi = np.array([di, dj]) * lat.dx
        s = (xi[0] * (u[0][jy, jx] - u[0][iy, ix]) + xi[1] * (u[1][jy, jx] - u[1][iy, ix])) / st.length[k] ** 2
        code = b.code[k][iy, ix]
        crushed = code >= n
        p = b.plastic[k][iy, ix]
        e = np.where(crushed, np.minimum(np.maximum(s - p, -b.residual_table[code]), 0.0), s)
        g = b.c_table[code] * e * st.weight[k] * lat.volume / st.length[k]
        for c in range(2):
            f[c][iy, ix] += g * xi[c]
            f[c][jy, jx] -= g * xi[c]
    return f


@pytest.mark.parametrize("strain", [-1.5, -1.4, -0.5, 0.5])
def test_crushed_pass_gives_the_crushed_law_force(strain):
    """With bonds crushed, each node's force equals a NumPy sum of the law (intact bonds elastic,
    crushed ones elastic-perfectly plastic in compression from their plastic stretch, no tension)
    at strains past, below and above the crushing one (x f_c/E); measured 2.4e-16 to 4.1e-16 of
    the largest force (4e-15 allowed)."""
    model, field, _ = crushed_state()
    u = uniaxial_strain(model, strain * FC / E)
    field.evaluate(u)  # bonds newly crushed in a call carry nothing in it
    field.evaluate(u)
    expect = numpy_linear_forces(model, u)
    assert np.count_nonzero(model.bonds.crushed()) > 0
    assert np.max(np.abs(field.force - expect)) <= 4e-15 * np.max(np.abs(expect))


def test_crushed_kernel_equals_compressive_kernel_before_any_bond_is_crushed():
    """Nothing crushed yet: the crushed kernel's vectorised loop is the compressive one's, bit for bit."""
    model = build_model(crushed_block())
    plain = build_model(crushed_block(**{"material.crushed_strength": None}))
    u = uniaxial_strain(model, -0.9 * FC / E)
    u[0] += 1e-9 * np.sin(model.lattice.coordinates[1] * 3e3)  # shear: every bond direction differs
    results = []
    for m in (model, plain):
        field = ForceField(m, linear=False, breaking=True)
        energies = field.evaluate(u, energy=True)
        results.append((field.force.copy(), energies))
    assert np.array_equal(results[0][0], results[1][0])
    assert results[0][1] == results[1][1]


VECTORISED = """
import json, re, sys
import numpy as np
sys.path.insert(0, {tests!r})
from test_crushing import FC, E, crushed_block, uniaxial_strain
from icepd.kernels import bond_force as bf
from icepd.model import build_model
from icepd.solvers.forces import ForceField
for changes in ({{"material.crushed_strength": None}}, {{}}):
    model = build_model(crushed_block(**{{"material.bond_law": "trilinear", "material.tensile_strength": 1e6, **changes}}))
    field = ForceField(model, linear=False, breaking=True)
    field.evaluate(uniaxial_strain(model, -0.5 * FC / E), energy=False)
asm = bf.PAIR_SWEEPS[False].inspect_asm()
print(json.dumps([len(re.findall(r"\\bv?sqrtpd\\b", text)) for text in asm.values()]))
"""


@pytest.mark.slow
def test_crushed_kernel_keeps_the_vectorised_loop(tmp_path):
    """The nonlinear pair kernel with crushed bonds has the packed square roots of the one with
    compressive failure alone (compiled afresh; before the twin codes it had none, docs/crushing.md).
    About 1 minute (two cold compiles)."""
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)}
    tests = os.path.dirname(os.path.abspath(__file__))
    out = subprocess.run(
        [sys.executable, "-c", VECTORISED.format(tests=tests)], env=env, check=True, capture_output=True, text=True
    )
    compressive, crushed = json.loads(out.stdout.strip().splitlines()[-1])
    assert compressive > 0
    assert crushed >= compressive
