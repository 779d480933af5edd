"""The text report of a finished run: the lines ``icepd run`` prints, from the run's summary alone."""

from __future__ import annotations

from pathlib import Path


def run_report(s: dict, out: Path, pictures: bool) -> list[str]:
    """The report of a run with summary ``s`` written to ``out``; ``pictures``: list its PNG files."""
    lines = [f"{s['name']}: {s['kind']} run, {s['nodes']} nodes, {s['bonds']} bonds"]
    if s["kind"] == "static":
        state = "converged" if s["converged"] else "NOT converged"
        lines.append(f"ADR {state} in {s['iterations']} iterations, residual {s['residual']:.2e}")
    elif s["kind"] == "quasistatic":
        lines += quasistatic_lines(s)
    else:
        lines += dynamic_lines(s)
    if "compile_seconds" in s:
        lines.append(f"compile: {s['compile_seconds']:.1f} s (numba kernels compiled, or loaded from numba's cache)")
    lines.append(
        f"{s['bond_updates_per_second'] / 1e6:.0f} million bond updates per second over "
        f"{s['solver_seconds']:.1f} s of solver work, {s['wall_seconds']:.1f} s wall"
    )
    lines.append(f"results: {out}/ (result.h5, fields.vtu, summary.json)")
    if pictures:
        lines.append(f"pictures: {out}/ ({', '.join(sorted(p.name for p in Path(out).glob('*.png')))})")
    return [lines[0]] + [f"  {line}" for line in lines[1:]]


def dynamic_lines(s: dict) -> list[str]:
    """Steps, broken bonds, energy balance, the fracture measures and the crack speeds."""
    lines = [
        f"{s['steps']} steps of {s['dt']:.3g} s, {s['broken_bonds']} bonds broken, "
        f"energy balance error {s['energy_balance_error']:.2e}"
    ]
    for key in ("intergranular_fraction", "damaged_area_fraction", "gb_bond_share"):
        if key in s and s[key] is not None:
            lines.append(f"{key.replace('_', ' ')}: {s[key]:.4g}")
    return lines + crack_speed_lines(s)


def crack_speed_lines(s: dict) -> list[str]:
    """Crack speeds with their uncertainty and window; coalescence jumps apart (analysis/metrics.py)."""
    lines = []
    if s.get("max_crack_speed") is not None:
        mean = (
            ""
            if s.get("mean_crack_speed") is None
            else (f", mean {s['mean_crack_speed']:.0f} +- {s['mean_crack_speed_error']:.0f}")
        )
        lines.append(
            f"crack speed: max {s['max_crack_speed']:.0f} +- {s['max_crack_speed_error']:.0f} m/s{mean} "
            f"(fits over {s['crack_speed_window'] * 1e6:.2g} us; Rayleigh speed {s['rayleigh_speed']:.0f} m/s)"
        )
    jumps = s.get("coalescence") or []
    if jumps:
        big = max(jumps, key=lambda ev: ev["length"])
        lines.append(
            f"coalescence: {len(jumps)} jump(s) of the crack tip (damage ahead linking up, not a speed); "
            f"largest {big['length'] * 1e3:.2f} mm at {big['time'] * 1e6:.2f} us"
        )
    return lines


def quasistatic_lines(s: dict) -> list[str]:
    """The lines of a quasi-static summary ``s``: load steps, solves, peak, strength, failure."""
    lines = [
        f"{s['steps_done']} of {s['load_steps']} load steps to {s['final_displacement']:.4g} m on "
        f"'{s['control_condition']}' ({s['control_component']}); {s['solves']} solves "
        f"({s['solves_per_step']:.1f} per step), {s['cg_iterations']} CG iterations, "
        f"{s['factorisations']} factorisations"
    ]
    if s["peak_force"] is not None:
        lines.append(
            f"peak force {s['peak_force']:.5g} N at {s['displacement_at_peak']:.4g} m; "
            f"fracture work {s['fracture_work']:.4g} J"
        )
    if s.get("strength") is not None:
        line = f"strength ({s['strength_measure'].replace('_', ' ')}): {s['strength'] / 1e6:.4g} MPa"
        if s.get("failure_load") is not None:
            line += f" at the failure load {s['failure_load']:.5g} N"
        if s.get("strength_hondros") is not None:
            line += f"; Hondros centre stress ({s['half_angle']:g} deg arcs) {s['strength_hondros'] / 1e6:.4g} MPa"
        lines.append(line)
    lines.append(
        f"{s['broken_bonds']} bonds broken (intergranular fraction "
        + (f"{s['intergranular_fraction']:.3g})" if s["intergranular_fraction"] is not None else "-)")
    )
    if s["unstable_steps"]:
        steps = ", ".join(str(v) for v in s["unstable_steps"][:10]) + (" ..." if len(s["unstable_steps"]) > 10 else "")
        lines.append(
            f"UNSTABLE crack growth (snap-back: bonds broke at a fixed displacement and the force "
            f"dropped) in steps {steps}"
        )
    if s["complete_failure"]:
        lines.append(
            f"complete failure in step {s['failure_step']} (force below "
            f"{100 * s.get('stop_force_fraction', 0.01):.3g}% of the peak)"
        )
    if s["stopped"]:
        lines.append(f"STOPPED: {s['stopped']}")
    return lines
