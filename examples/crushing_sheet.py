"""A driven ice sheet crushing against a still structure, with compressive bond failure.

The sheet of ``cases/driven_sheet.toml`` (0.40 x 0.30 m, 30 mm thick, 15 mm grains, dx = 2.5 mm,
driven through its absorbing far field) with softening bonds (f_t = 1 MPa, Gc = 1 J/m^2) that
also fail in compression (f_c = 10 MPa), against the case's 50 mm pier or a 50 mm flat face,
crushed ice cleared (``contact.clear_damage``), kept as rubble with ice-ice contact, or crushed
bonds that carry f_r = 2 MPa afterwards (``material.crushed_strength``).  Printed
per variant: the peak and mean load after first contact, the share of the time in contact, the
load events (rises through 20% of the peak), the farthest node with damage > 0.5 from the
structure's centre (in structure widths D) and the energy balance.  Numbers: docs/crushing.md.

    python examples/crushing_sheet.py                 # the seven rows, about 12 minutes on 2 cores
    python examples/crushing_sheet.py flat-clear 2.0 20   # one variant: speed (m/s), duration (ms)
"""

from __future__ import annotations

import sys

import numpy as np

from icepd.case import apply_overrides, case_from_dict, read_case_dict
from icepd.case.shipped import resolve
from icepd.driver.runner import run
from icepd.kernels.bond_state import damage

WIDTH = 0.05  # m, both structures


def ice_overrides(case: str = "crushing_face") -> list[str]:
    """The crushing ice of a shipped case as overrides: its ``[material]`` table (softening bonds,
    f_t = 1 MPa, Gc = 1 J/m^2, f_c = 10 MPa) without ``crushed_strength``, which the variants set."""
    material = read_case_dict(resolve(case, "case"))["material"]
    return [f"material.{k}={v!r}" for k, v in material.items() if k not in ("model", "crushed_strength")]


ICE = [
    *ice_overrides(),
    "solver.history_every=5",
    "solver.snapshot_every=0",
    "output.figures=false",
    "output.vtu=false",
]
VARIANTS = {
    "pier-clear": (False, ["contact.clear_damage=0.7"]),
    "pier-rubble": (False, ["contact.self_contact=true"]),
    "flat-clear": (True, ["contact.clear_damage=0.7"]),
    "pier-crushed": (False, ["material.crushed_strength=2e6"]),
    "flat-crushed": (True, ["material.crushed_strength=2e6"]),
}
DEFAULT_RUNS = [
    ("pier-clear", 0.5, 10.0),
    ("pier-rubble", 0.5, 10.0),
    ("flat-clear", 0.5, 10.0),
    ("flat-clear", 2.0, 20.0),
    ("pier-crushed", 0.5, 10.0),
    ("flat-crushed", 0.5, 10.0),
    ("flat-crushed", 2.0, 10.0),
]


def crushing_case(variant: str, speed: float, duration_ms: float):
    """The case of one variant at far-field ``speed`` (m/s) for ``duration_ms``."""
    flat, keys = VARIANTS[variant]
    data = read_case_dict(resolve("driven_sheet", "case"))
    if flat:  # the face half a cell beyond the sheet's right edge (x = 0.40 m): first contact after 1.25 mm
        data["indenter"] = [{"shape": "flat", "center": [0.40125, 0.15], "width": WIDTH, "depth": 0.02}]
    dt = data["solver"]["dt"]
    steps = int(round(duration_ms * 1e-3 / dt))
    overrides = [*ICE, *keys, f"sheet.speed=[{speed},0.0]", f"solver.steps={steps}"]
    return case_from_dict(apply_overrides(data, overrides))


def measure(variant: str, speed: float, duration_ms: float) -> dict:
    """Run one variant; the load statistics after first contact and the damage extent."""
    case = crushing_case(variant, speed, duration_ms)
    r = run(case, None, background=None)
    h = r.history
    load = np.array(h["indenter_0_load"])
    touched = np.flatnonzero(load > 0)
    after = load[touched[0] :] if len(touched) else load
    on = after > 0.2 * after.max() if after.max() > 0 else np.zeros(len(after), dtype=bool)
    events = int(np.count_nonzero(on[1:] & ~on[:-1]) + (1 if len(on) and on[0] else 0))
    ind = r.model.contact.indenters[0]
    x, y = r.model.lattice.coordinates
    broken = (damage(r.model.lattice, r.model.bonds) > 0.5) & r.model.lattice.real
    reach = float(np.max(np.hypot(x - ind.center[0], y - ind.center[1])[broken])) / WIDTH if broken.any() else 0.0
    return {
        "variant": variant,
        "speed": speed,
        "duration_ms": duration_ms,
        "peak_kN": float(load.max()) / 1e3,
        "mean_kN": float(after.mean()) / 1e3,
        "contact_share": float(np.mean(after > 0)),
        "events": events,
        "damage_reach_D": reach,
        "cleared_nodes": int(h["cleared_nodes"][-1]) if "cleared_nodes" in h else 0,
        "energy_balance_error": float(r.summary["energy_balance_error"]),
    }


def main(runs=DEFAULT_RUNS) -> list[dict]:
    rows = []
    print(
        "| variant | v (m/s) | run (ms) | peak (kN) | mean (kN) | in contact | events | damage > 0.5 within | cleared | energy balance |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    for variant, speed, duration in runs:
        m = measure(variant, speed, duration)
        rows.append(m)
        print(
            f"| {variant} | {speed} | {duration:g} | {m['peak_kN']:.2f} | {m['mean_kN']:.3f} | {m['contact_share']:.1%} | "
            f"{m['events']} | {m['damage_reach_D']:.2f} D | {m['cleared_nodes']} | {m['energy_balance_error']:.1e} |",
            flush=True,
        )
    return rows


if __name__ == "__main__":
    if len(sys.argv) == 4:
        main([(sys.argv[1], float(sys.argv[2]), float(sys.argv[3]))])
    else:
        main()
