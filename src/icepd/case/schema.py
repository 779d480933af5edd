"""The case schema: one frozen dataclass per TOML table, each field with its checks.

A field is made by :func:`_spec` with its accepted type (``kind``), an
optional single-value check, the allowed values and a doc string with the
unit; :mod:`icepd.case.checks` reads that metadata to validate a raw dict,
and the documentation's case-file reference is generated from it.  Units
are SI.  :class:`Case` is the validated whole; :data:`TABLES`,
:data:`ARRAYS` and :data:`TOP_SCALARS` name the top-level keys.

(About 420 lines: one dataclass per table, every field with its doc; the
checks are in :mod:`icepd.case.checks`.)
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

import tomli_w

EDGES = ("left", "right", "bottom", "top")
COMPONENTS = ("x", "y")


class CaseError(ValueError):
    """A case file or override is invalid; the message names the key."""


# --------------------------------------------------------------------------- schema


def _spec(default=dataclasses.MISSING, *, kind, check=None, allowed=None, doc=""):
    """Field with validation metadata: ``kind`` is the accepted Python type(s)."""
    meta = {"kind": kind, "check": check, "allowed": allowed, "doc": doc}
    if default is dataclasses.MISSING:
        return field(metadata=meta)
    if isinstance(default, list):
        return field(default_factory=lambda d=default: list(d), metadata=meta)
    return field(default=default, metadata=meta)


def _positive(v):
    return v > 0, "must be > 0"


def _non_negative(v):
    return v >= 0, "must be >= 0"


def _point(v):
    ok = len(v) == 2 and all(isinstance(a, (int, float)) and math.isfinite(a) for a in v)
    return ok, "must be a pair of finite numbers [x, y] (m)"


NUM = (int, float)


#: the keys of each ``plate.shape`` besides lx, ly and thickness (checked in :mod:`icepd.case.shapes`)
PLATE_SHAPE_KEYS = {
    "rectangle": (),
    "disc": ("diameter",),
    "ring": ("diameter", "inner_diameter"),
    "polygon": ("outline",),
}
PLATE_OPTIONAL_KEYS = {"disc": ("center",), "ring": ("center",)}


@dataclass(frozen=True)
class PlateSpec:
    """The specimen: the grid's rectangle ``[0, lx] x [0, ly]`` and the outline cut from it.

    For a shape other than the rectangle, lx and ly default to the outline's
    extent (the disc's diameter; the polygon's largest x and y); given, they
    must hold the outline.  Nodes outside the outline do not exist and bonds
    crossing it are cut, as for a ``[[cutout]]`` (docs/strength.md, "Specimen shapes").
    """

    lx: float | None = _spec(
        None, kind=NUM, check=_positive, doc="plate length along x (m); required for shape = 'rectangle'"
    )
    ly: float | None = _spec(
        None, kind=NUM, check=_positive, doc="plate length along y (m); required for shape = 'rectangle'"
    )
    thickness: float = _spec(1.0, kind=NUM, check=_positive, doc="thickness b (m); cancels out")
    shape: str = _spec(
        "rectangle",
        kind=str,
        allowed=tuple(PLATE_SHAPE_KEYS),
        doc="the specimen's outline in the grid rectangle: 'rectangle' (all of it); 'disc' (diameter, center); "
        "'ring' (diameter, inner_diameter, center); 'polygon' (outline: any simple polygon, e.g. a dog-bone)",
    )
    diameter: float | None = _spec(
        None, kind=NUM, check=_positive, doc="disc, ring: outer diameter D (m); lx and ly default to D"
    )
    inner_diameter: float | None = _spec(
        None, kind=NUM, check=_positive, doc="ring: diameter of the central hole (m), < diameter"
    )
    center: list | None = _spec(
        None, kind=list, check=_point, doc="disc, ring: centre [x, y] (m); default the grid's centre [lx/2, ly/2]"
    )
    outline: list | None = _spec(
        None,
        kind=list,
        doc="polygon: corners [[x, y], ...] (m), at least 3, not self-intersecting, in [0, lx] x [0, ly]; "
        "lx and ly default to the largest x and y",
    )


@dataclass(frozen=True)
class GridSpec:
    nx: int = _spec(kind=int, check=lambda v: (v >= 2, "must be >= 2"), doc="real nodes along x")
    ny: int = _spec(kind=int, check=lambda v: (v >= 2, "must be >= 2"), doc="real nodes along y")
    horizon_factor: float | None = _spec(
        None, kind=NUM, check=lambda v: (v >= 1.0, "must be >= 1 (horizon at least one grid spacing)"), doc="delta / dx"
    )
    horizon: float | None = _spec(None, kind=NUM, check=_positive, doc="absolute horizon delta (m)")
    virtual_layers: int = _spec(3, kind=int, check=lambda v: (v >= 1, "must be >= 1"))
    partial_volume: bool = _spec(
        True, kind=bool, doc="weight bonds near delta by the volume fraction inside the horizon"
    )
    surface_correction: bool = _spec(
        False,
        kind=bool,
        doc="stiffen the bonds of nodes near free edges (outline, cut-outs) so that a uniform strain "
        "stores the bulk energy there (Madenci & Oterkus energy method; docs/softening.md, "
        "'Surface correction'); off: the paper's bonds",
    )


@dataclass(frozen=True)
class MaterialSpec:
    model: str = _spec("isotropic", kind=str, allowed=("isotropic", "ice"))
    E: float = _spec(
        9.584e9,
        kind=NUM,
        check=_positive,
        doc="Young's modulus (Pa); stiffness of 'isotropic', and the E of Eq 7 for both models",
    )
    density: float = _spec(917.0, kind=NUM, check=_positive, doc="mass density (kg/m^3)")
    Gc: float = _spec(2.6182, kind=NUM, check=_positive, doc="critical energy release rate (J/m^2)")
    critical_stretch: float | None = _spec(
        None, kind=NUM, check=_positive, doc="interior critical stretch; overrides Eq 7"
    )
    gbc: float = _spec(
        1.0,
        kind=NUM,
        check=_positive,
        doc="grain-boundary coefficient s0_GB / s0_GI (Eq 8); with bond_law = 'bilinear' it scales both "
        "stretches of grain-boundary bonds (strength gbc f_t, fracture energy gbc^2 Gc)",
    )
    bond_law: str = _spec(
        "pmb",
        kind=str,
        allowed=("pmb", "bilinear", "trilinear"),
        doc="'pmb': the paper's brittle bonds, linear to the critical stretch of Eq 7 (set by Gc and "
        "the horizon), then broken; 'trilinear': softening bonds (Hobbs et al. 2022) with a tensile "
        "strength: linear to the strength, a steep drop to 25% of it at 1.5 times its stretch, then a "
        "tail to zero set so that a straight cut through the lattice costs exactly Gc; the strength of "
        "a specimen is then tensile_strength at any horizon; 'bilinear': one linear softening branch "
        "(Zaccariotto et al. 2015), whose strength still grows as the horizon shrinks (kept for "
        "comparison; docs/strength.md, 'Softening bonds')",
    )
    tensile_strength: float | None = _spec(
        None,
        kind=NUM,
        check=_positive,
        doc="f_t (Pa), the tensile strength of a softening bond_law (required there, refused with 'pmb'); "
        "freshwater ice 0.7-3 MPa",
    )
    compressive_strength: float | None = _spec(
        None,
        kind=NUM,
        check=_positive,
        doc="f_c (Pa): bonds also break in compression, at the stretch -f_c / E (the compressive "
        "counterpart of s0 = f_t / E; dynamic runs); default none: bonds fail in tension only, and "
        "compression fails only through lateral tension; freshwater ice 5-25 MPa (docs/crushing.md)",
    )
    crushed_strength: float | None = _spec(
        None,
        kind=NUM,
        check=_positive,
        doc="f_r (Pa), below compressive_strength: a bond that fails in compression is crushed instead of "
        "broken -- no tension, compression up to the stretch -f_r / E, elastic-perfectly plastic: crushed "
        "ice that carries pressure while it is squeezed out (docs/crushing.md); default none: it breaks",
    )
    q11: float = _spec(12.624e9, kind=NUM, check=_positive, doc="ice: stiffness along the c-axis (Pa)")
    q22: float = _spec(10.328e9, kind=NUM, check=_positive, doc="ice: stiffness across the c-axis (Pa)")
    q12: float | None = _spec(
        None, kind=NUM, check=_positive, doc="ice: Q12 (Pa); default Q22/3 (paper), Gammon 2.834e9 (fitted)"
    )
    q66: float | None = _spec(
        None,
        kind=NUM,
        check=_positive,
        doc="ice, crystal = 'fitted': in-plane shear stiffness Q66 (Pa); default Gammon 3.014e9",
    )
    crystal: str = _spec(
        "paper",
        kind=str,
        allowed=("paper", "fitted"),
        doc="ice: 'paper' two-family law (Eqs 9-17, c-axes snapped) or 'fitted' constants per "
        "lattice direction at the exact angles (docs/physics.md, 'Crystal laws')",
    )
    calibrate: bool = _spec(
        True,
        kind=bool,
        doc="scale c1 so the lattice sum equals the continuum integral "
        "(isotropic and paper law; the fitted law is fitted to the lattice sum)",
    )


@dataclass(frozen=True)
class GrainsSpec:
    count: int | None = _spec(None, kind=int, check=lambda v: (v >= 1, "must be >= 1"))
    mean_size: float | None = _spec(None, kind=NUM, check=_positive, doc="sqrt(area per grain) (m)")
    seed: int = _spec(0, kind=int)
    relax: int = _spec(2, kind=int, check=_non_negative, doc="Lloyd relaxation iterations")
    seeds: list | None = _spec(None, kind=list, doc="explicit seed points [[x, y], ...] (m)")
    theta_deg: Any = _spec(
        None, kind=(int, float, list), doc="c-axis angle(s) in degrees: one for all grains or one per grain"
    )
    file: str | None = _spec(None, kind=str, doc="CSV with columns x,y,theta (m, m, rad), relative to the case file")
    type2: str = _spec("snap", kind=str, allowed=("snap",), doc="how type-2 bonds are chosen")
    flaw_fraction: float = _spec(
        0.0,
        kind=NUM,
        check=lambda v: (0.0 <= v < 1.0, "must be in [0, 1)"),
        doc="fraction of the grain-boundary facets (the boundaries between two neighbouring grains) "
        "that are pre-cracked: their bonds are removed at t = 0, as pre-cracks are (flaws of one grain "
        "facet, where cracks in ice nucleate; docs/strength.md)",
    )
    flaw_count: int = _spec(
        0,
        kind=int,
        check=lambda v: (v >= 0, "must be >= 0"),
        doc="pre-crack the N longest grain-boundary facets (most bonds across) instead of a random "
        "fraction: where cracks in ice nucleate first (docs/softening.md); not with flaw_fraction",
    )
    flaw_seed: int | None = _spec(
        None, kind=int, doc="random seed of the choice of flawed facets (default: grains.seed)"
    )


@dataclass(frozen=True)
class SolverSpec:
    kind: str = _spec(kind=str, allowed=("static", "dynamic", "quasistatic"))
    kinematics: str = _spec("nonlinear", kind=str, allowed=("linear", "nonlinear"))
    dt: float | None = _spec(None, kind=NUM, check=_positive, doc="time step (s); dynamic")
    steps: int | None = _spec(None, kind=int, check=lambda v: (v >= 1, "must be >= 1"))
    breaking: bool | None = _spec(
        None, kind=bool, doc="bond breaking; default on for dynamic and quasistatic, off for static"
    )
    tolerance: float = _spec(1e-6, kind=NUM, check=_positive, doc="static: ||F_int + b|| / ||b||")
    max_iterations: int = _spec(200000, kind=int, check=lambda v: (v >= 1, "must be >= 1"))
    check_every: int = _spec(20, kind=int, check=lambda v: (v >= 1, "must be >= 1"))
    history_every: int = _spec(10, kind=int, check=lambda v: (v >= 1, "must be >= 1"))
    initial_velocity: list | None = _spec(
        None, kind=list, check=_point, doc="dynamic: [vx, vy] (m/s) of the whole sheet at t = 0 (free components)"
    )
    snapshot_every: int = _spec(0, kind=int, check=_non_negative, doc="0: no snapshots")
    precision: str = _spec(
        "float64",
        kind=str,
        allowed=("float64", "float32"),
        doc="force kernel precision; float32 is faster for dynamics, not for static solves",
    )
    checkpoint_every: int = _spec(
        0,
        kind=int,
        check=_non_negative,
        doc="dynamic and quasistatic: write a restart file every N time steps or load steps (0: not by "
        "steps; docs/getting-started.md, 'Long runs')",
    )
    checkpoint_seconds: float = _spec(
        0.0,
        kind=NUM,
        check=_non_negative,
        doc="dynamic and quasistatic: write a restart file every S seconds of wall time, after the step "
        "then running (0: not by time)",
    )
    load_steps: int = _spec(
        50,
        kind=int,
        check=lambda v: (v >= 1, "must be >= 1"),
        doc="quasistatic: load steps to the final prescribed displacement (history samples)",
    )
    break_band: float = _spec(
        1e-3,
        kind=NUM,
        check=lambda v: (0 <= v < 0.5, "must be in [0, 0.5)"),
        doc="quasistatic: bonds within this relative band of the critical one break together",
    )
    max_solves: int = _spec(
        20000,
        kind=int,
        check=lambda v: (v >= 1, "must be >= 1"),
        doc="quasistatic: most linear solves in one load step (the run stops beyond)",
    )
    stop_force_fraction: float = _spec(
        0.01,
        kind=NUM,
        check=lambda v: (0 <= v < 1, "must be in [0, 1)"),
        doc="quasistatic: stop once the force has fallen below this fraction of its peak (complete failure)",
    )
    cascade: str = _spec(
        "global",
        kind=str,
        allowed=("global", "local"),
        doc="quasistatic: how the rounds of a snap-back re-equilibrate: 'global', the whole body (an exact "
        "equilibrium after every round); 'local', a window around the broken bonds, then a global check "
        "(faster; docs/strength.md)",
    )
    teeth: int = _spec(
        16,
        kind=int,
        check=lambda v: (v >= 2, "must be >= 2"),
        doc="quasistatic with a softening bond_law: teeth of the saw-tooth that replaces the softening "
        "envelope (Rots' sequentially linear analysis: the strength and Gc are exact for any count, the "
        "curve between them finer with more teeth; each bond fails once per tooth)",
    )


BC_TYPES = ("fixed", "velocity", "traction", "pin", "displacement", "force")
#: the unit of ``value`` per condition type
BC_UNITS = {"velocity": "m/s", "traction": "Pa", "displacement": "m", "force": "N"}


@dataclass(frozen=True)
class BCSpec:
    type: str = _spec(kind=str, allowed=BC_TYPES)
    edge: str | None = _spec(None, kind=str, allowed=EDGES)
    region: dict | None = _spec(
        None,
        kind=dict,
        doc="instead of edge: {box = [xmin, xmax, ymin, ymax]}, {disc = [x, y, r]} (m) or "
        "{arc = {center = [x, y], radius = R, depth = d, angle = deg, half_angle = deg}} (an annular "
        "sector: within d inside the circle R, within half_angle of the direction angle, e.g. a platen "
        "on a disc), the real nodes inside (closed set)",
    )
    components: list = _spec(["x", "y"], kind=list, doc="fixed/pin: components held")
    component: str | None = _spec(
        None, kind=str, allowed=COMPONENTS, doc="velocity/traction/displacement/force: component"
    )
    value: float | None = _spec(
        None,
        kind=NUM,
        doc="velocity (m/s), traction (Pa), displacement (m, final) or total force (N), global axis sign",
    )
    at: list | None = _spec(None, kind=list, check=_point, doc="pin: point [x, y] (m); the nearest node is pinned")
    no_fail: bool | None = _spec(
        None,
        kind=bool,
        doc="bonds touching the condition's nodes never break; default "
        "true for velocity and displacement, false otherwise",
    )
    name: str | None = _spec(None, kind=str, doc="label in histories and reports (default 'bc.I')")
    layers: bool | None = _spec(
        None,
        kind=bool,
        doc="fixed/velocity/displacement on an edge: true (default) acts on virtual layers outside the "
        "edge; false on the edge's outermost real row, with no layers outside it: a roller grip, its row "
        "free to contract across the load (the layers' bonds restrain it; docs/softening.md)",
    )
    ramp: float | None = _spec(
        None,
        kind=NUM,
        doc="velocity: time (s) over which the layer speeds up linearly "
        "from rest to value; 0 or absent: moves at value from t = 0 (the paper)",
    )


@dataclass(frozen=True)
class PrecrackSpec:
    start: list = _spec(kind=list, check=_point)
    end: list = _spec(kind=list, check=_point)


CUTOUT_KEYS = {"circle": ("center", "radius"), "polygon": ("vertices",), "rectangle": ("xmin", "xmax", "ymin", "ymax")}


@dataclass(frozen=True)
class CutoutSpec:
    """A shape removed from the plate (nodes strictly inside do not exist, no bond crosses it)."""

    shape: str = _spec(kind=str, allowed=tuple(CUTOUT_KEYS))
    center: list | None = _spec(None, kind=list, check=_point, doc="circle: centre [x, y] (m)")
    radius: float | None = _spec(None, kind=NUM, check=_positive, doc="circle: radius (m)")
    vertices: list | None = _spec(None, kind=list, doc="polygon: [[x, y], ...] (m), at least 3, not self-intersecting")
    xmin: float | None = _spec(None, kind=NUM, doc="rectangle: bounds (m)")
    xmax: float | None = _spec(None, kind=NUM)
    ymin: float | None = _spec(None, kind=NUM)
    ymax: float | None = _spec(None, kind=NUM)


@dataclass(frozen=True)
class RegionSpec:
    xmin: float = _spec(kind=NUM)
    xmax: float = _spec(kind=NUM)
    ymin: float = _spec(kind=NUM)
    ymax: float = _spec(kind=NUM)


@dataclass(frozen=True)
class OutputSpec:
    figures: bool = _spec(True, kind=bool)
    vtu: bool = _spec(True, kind=bool)


INDENTER_SHAPES = ("circle", "polygon", "flat")


@dataclass(frozen=True)
class IndenterSpec:
    """A rigid body pressed into the ice (docs/ice_loads.md); positions at t = 0."""

    shape: str = _spec(
        kind=str,
        allowed=INDENTER_SHAPES,
        doc="'circle' (center, radius); 'polygon' (vertices: a simple polygon, e.g. a wedge); "
        "'flat' (a rectangle: the leading face's center and width, depth behind it)",
    )
    center: list | None = _spec(
        None, kind=list, check=_point, doc="circle: centre [x, y] (m); flat: centre of the leading face (m)"
    )
    radius: float | None = _spec(None, kind=NUM, check=_positive, doc="circle: radius (m)")
    vertices: list | None = _spec(None, kind=list, doc="polygon: corners [[x, y], ...] (m), at least 3")
    width: float | None = _spec(None, kind=NUM, check=_positive, doc="flat: face width across the motion (m)")
    depth: float | None = _spec(None, kind=NUM, check=_positive, doc="flat: extent along the motion (m); default width")
    direction: list | None = _spec(
        None,
        kind=list,
        check=_point,
        doc="[dx, dy]: the way the body goes into the ice; default its velocity, else against solver.initial_velocity",
    )
    velocity: list = _spec([0.0, 0.0], kind=list, check=_point, doc="[vx, vy] (m/s); [0, 0]: held still")
    ramp: float | None = _spec(
        None,
        kind=NUM,
        check=_non_negative,
        doc="time (s) over which the body speeds up linearly from rest; 0: from t = 0",
    )
    # a compliant structure: the body on a spring-mass-dashpot along ``direction`` (docs/ice_loads.md)
    structure_mass: float | None = _spec(
        None,
        kind=NUM,
        check=_positive,
        doc="compliant structure: modal mass m (kg) of the body on its spring, for the plate's thickness "
        "(the contact force is in N for plate.thickness); omitted: a rigid body on its prescribed motion",
    )
    structure_stiffness: float | None = _spec(
        None, kind=NUM, check=_positive, doc="compliant structure: spring stiffness k (N/m); or structure_frequency"
    )
    structure_frequency: float | None = _spec(
        None,
        kind=NUM,
        check=_positive,
        doc="compliant structure: undamped natural frequency f_n (Hz), k = m (2 pi f_n)^2; or structure_stiffness",
    )
    structure_damping: float | None = _spec(
        None,
        kind=NUM,
        check=_non_negative,
        doc="compliant structure: damping ratio zeta (c = 2 zeta sqrt(k m)); default 0",
    )
    structure_initial_displacement: float | None = _spec(
        None, kind=NUM, doc="compliant structure: q(0) (m) along direction, from the spring's rest position; default 0"
    )
    structure_initial_velocity: float | None = _spec(
        None, kind=NUM, doc="compliant structure: dq/dt(0) (m/s) along direction; default 0"
    )


#: the keys of a compliant structure (``[[indenter]]`` on a spring-mass-dashpot)
STRUCTURE_KEYS = (
    "structure_mass",
    "structure_stiffness",
    "structure_frequency",
    "structure_damping",
    "structure_initial_displacement",
    "structure_initial_velocity",
)


@dataclass(frozen=True)
class ContactSpec:
    """Penalty contact between ice nodes and the indenters (docs/ice_loads.md)."""

    stiffness: float | None = _spec(
        None,
        kind=NUM,
        check=_positive,
        doc="penalty k (N/m^4: force density per metre of overlap); default: docs/ice_loads.md",
    )
    distance: float | None = _spec(None, kind=NUM, check=_positive, doc="contact distance (m); default dx/2")
    mu: float = _spec(0.0, kind=NUM, check=_non_negative, doc="Coulomb friction coefficient")
    self_contact: bool = _spec(False, kind=bool, doc="ice-ice contact of fragments: nodes no longer bonded repel")
    self_distance: float | None = _spec(
        None, kind=NUM, check=_positive, doc="ice-ice contact radius (m); default 0.9 dx"
    )
    clear_damage: float | None = _spec(
        None,
        kind=NUM,
        check=lambda v: (0.0 < v <= 1.0, "must be in (0, 1]"),
        doc="crushed ice leaves the model: a real node whose damage (share of its bonds broken) reaches "
        "this value is cleared, with its mass and energy accounted (docs/crushing.md); default none",
    )
    clear_every: int = _spec(
        10, kind=int, check=lambda v: (v >= 1, "must be >= 1"), doc="steps between checks for crushed ice"
    )


@dataclass(frozen=True)
class SheetSpec:
    """A driven ice sheet: an absorbing far-field layer that pulls the ice towards ``speed``
    (docs/ice_loads.md, "A driven ice sheet"; checks in :mod:`icepd.case.sheet`)."""

    speed: list = _spec(kind=list, check=_point, doc="[vx, vy] (m/s): the far-field velocity of the sheet")
    edges: list = _spec(
        ["left", "top", "bottom"],
        kind=list,
        doc="the plate edges that border the far field (a damping layer inside each); of left, right, bottom, top",
    )
    layer_width: float | None = _spec(
        None, kind=NUM, check=_positive, doc="width L of the damping layer (m); default 15 dx"
    )
    layer_damping: float | None = _spec(
        None,
        kind=NUM,
        check=_positive,
        doc="c_max (1/s), the damping rate at the plate edge; default 3 (p + 1) c_p / L (c_p the P-wave speed)",
    )
    layer_power: float = _spec(
        2.0, kind=NUM, check=lambda v: (1 <= v <= 4, "must be in [1, 4]"), doc="p of c = c_max (s/L)^p"
    )
    ramp: float = _spec(
        0.0,
        kind=NUM,
        check=_non_negative,
        doc="time (s) over which the far field speeds up linearly from rest (the sheet then starts at rest); "
        "0: the sheet moves at speed from t = 0",
    )
    water_drag: float = _spec(
        0.0,
        kind=NUM,
        check=_non_negative,
        doc="c_w (1/s): a drag -rho c_w (v - v_far) on every node (water moving with the far field)",
    )


@dataclass(frozen=True)
class StrengthSpec:
    """How a quasi-static run turns its peak force into a strength (docs/strength.md)."""

    measure: str = _spec(
        "none",
        kind=str,
        allowed=("none", "tension", "three_point_bending", "brazilian"),
        doc="the strength reported from the peak force F: 'tension': F / (ligament x thickness) (Pa); "
        "'three_point_bending': sigma_f = 3 F L / (2 b h^2) with L = span, b = plate.thickness, h = depth (Pa); "
        "'brazilian': the splitting strength 2 F / (pi D t) with D = diameter, t = plate.thickness (Pa)",
    )
    ligament: float | None = _spec(
        None,
        kind=NUM,
        check=_positive,
        doc="tension: width (m) of the section carrying the load; default the plate's width across the load direction",
    )
    span: float | None = _spec(None, kind=NUM, check=_positive, doc="three_point_bending: support span L (m)")
    depth: float | None = _spec(
        None, kind=NUM, check=_positive, doc="three_point_bending: beam depth h (m); default plate.ly"
    )
    diameter: float | None = _spec(
        None, kind=NUM, check=_positive, doc="brazilian: disc diameter D (m); default plate.diameter"
    )
    half_angle: float | None = _spec(
        None,
        kind=NUM,
        check=lambda v: (0 < v < 90, "must be in (0, 90) degrees"),
        doc="brazilian: half-angle alpha (degrees) of the platen arcs; adds Hondros' centre stress "
        "2 F / (pi D t) (sin 2 alpha - alpha) / sin alpha (Pa) to the summary",
    )


@dataclass(frozen=True)
class Case:
    """A validated case.  ``source`` is the file it came from (or None)."""

    name: str
    plate: PlateSpec
    grid: GridSpec
    material: MaterialSpec
    solver: SolverSpec
    bc: tuple[BCSpec, ...] = ()
    precrack: tuple[PrecrackSpec, ...] = ()
    no_fail: tuple[RegionSpec, ...] = ()
    cutout: tuple[CutoutSpec, ...] = ()
    grains: GrainsSpec | None = None
    output: OutputSpec = OutputSpec()
    indenter: tuple[IndenterSpec, ...] = ()
    contact: ContactSpec | None = None
    strength: StrengthSpec | None = None
    sheet: SheetSpec | None = None
    description: str = ""
    source: str | None = None

    # ---- derived quantities (pure, cheap)
    @property
    def dx(self) -> float:
        """Grid spacing (m)."""
        return self.plate.lx / self.grid.nx

    @property
    def horizon(self) -> float:
        """Horizon delta (m)."""
        if self.grid.horizon is not None:
            return float(self.grid.horizon)
        return float(self.grid.horizon_factor or 3.015) * self.dx

    @property
    def breaking(self) -> bool:
        if self.solver.breaking is not None:
            return self.solver.breaking
        return self.solver.kind in ("dynamic", "quasistatic")

    def to_dict(self) -> dict:
        """Plain dict of the resolved case (no None values), TOML-serialisable."""
        return _strip_none(_asdict(self))

    def to_toml(self) -> str:
        """The resolved case as TOML text (reads back to an equal case)."""
        return tomli_w.dumps(self.to_dict())


TABLES = {
    "plate": PlateSpec,
    "grid": GridSpec,
    "material": MaterialSpec,
    "solver": SolverSpec,
    "grains": GrainsSpec,
    "output": OutputSpec,
    "contact": ContactSpec,
    "strength": StrengthSpec,
    "sheet": SheetSpec,
}
ARRAYS = {"bc": BCSpec, "precrack": PrecrackSpec, "no_fail": RegionSpec, "cutout": CutoutSpec, "indenter": IndenterSpec}
TOP_SCALARS = {"name", "description"}


# --------------------------------------------------------------------------- dict out (TOML text: Case.to_toml)


def _asdict(obj):
    if dataclasses.is_dataclass(obj):
        return {f.name: _asdict(getattr(obj, f.name)) for f in dataclasses.fields(obj) if f.name != "source"}
    if isinstance(obj, (list, tuple)):
        return [_asdict(v) for v in obj]
    return obj


def _strip_none(obj):
    if isinstance(obj, dict):
        return {k: _strip_none(v) for k, v in obj.items() if v is not None and v != [] and v != ()}
    if isinstance(obj, list):
        return [_strip_none(v) for v in obj]
    return obj
