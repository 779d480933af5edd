"""Compare the failure mode of weak and strong grain boundaries.

Runs the paper's fracture case (section 5.4) for GBC = 0.5 and 2.0 and prints
the intergranular fraction next to the plate's share of grain-boundary bonds.

    python examples/gbc_comparison.py            # N = 100, 2500 steps
    python examples/gbc_comparison.py 40 200     # N = 40, 200 steps (a smoke test)
"""

import sys
from pathlib import Path

import icepd

CASE = Path(__file__).resolve().parents[1] / "cases" / "fracture.toml"


def main(n: int = 100, steps: int = 2500) -> dict:
    rows = {}
    for gbc in (0.5, 2.0):
        case = icepd.load_case(CASE, [f"grid.nx={n}", f"grid.ny={n}", f"solver.steps={steps}", f"material.gbc={gbc}"])
        s = icepd.run(case).summary  # out=None: nothing written
        rows[gbc] = s
        ratio = s["intergranular_ratio"]
        print(
            f"GBC = {gbc}: {s['broken_bonds']} bonds broken, intergranular fraction "
            f"{s['intergranular_fraction'] if s['intergranular_fraction'] is not None else float('nan'):.3f} "
            f"(grain-boundary share of bonds {s['gb_bond_share']:.3f}, ratio {ratio if ratio is not None else float('nan'):.2f})"
        )
    return rows


if __name__ == "__main__":
    main(*(int(a) for a in sys.argv[1:3]))
