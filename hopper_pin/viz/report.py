"""Human-readable gait reports (the paper's Table II and III layouts)."""

from __future__ import annotations

import numpy as np

from hopper_pin.dynamics import Dynamics
from hopper_pin.gaits.analysis import apex_energy
from hopper_pin.gaits.find import TIGHTER, FixedPoint, GaitResult
from hopper_pin.hybrid import Simulation
from hopper_pin.settings import DEFAULT_MAX_SPEED_MISMATCH, SURVIVAL_CAP


def _num(v: float) -> str:
    return f"{v:.6g}"


STATE_RESOLUTION = 1e-9
"""Absolute resolution of a fixed point's coordinates (the Newton tolerance is 1e-10)."""


def _state(v: float, resolution: float = STATE_RESOLUTION) -> str:
    """At most 6 significant digits, and none below ``resolution``: each digit printed is
    reproducible (a coordinate below the resolution prints as 0)."""
    if abs(v) < resolution:
        return "0"
    digits = int(np.floor(np.log10(abs(v)) - np.log10(resolution))) + 1
    return f"{v:.{max(1, min(6, digits))}g}"


def _change(fp: FixedPoint, name: str) -> str:
    """How far the free parameter ``name`` moved when solved again at tighter tolerances."""
    change = fp.parameter_change.get(name)
    if name not in fp.parameter_change:
        return "its reproducibility not measured"
    if change is None:
        return f"at tolerances {TIGHTER:g} times tighter the search failed: reproducibility unknown"
    return f"at tolerances {TIGHTER:g} times tighter it moves by {change:.1e} relative"


def _eig(v: complex) -> str:
    return _num(v.real) if abs(v.imag) < 1e-14 else f"{v.real:.6g}{v.imag:+.3g}j"


def _verdict(fp: FixedPoint, bound: float) -> str:
    """Whether the fixed point is a passive cycle: the whole state, ``xdot`` included, comes back."""
    change = f"energy change {fp.energy_change:.4e} J per cycle"
    if fp.passive:
        return f"  passive cycle: xdot comes back to within {abs(fp.speed_mismatch):.2e} m/s (bound {bound:g}); {change}"
    return (
        f"  ** NOT A CYCLE: xdot comes back {fp.speed_mismatch:+.4g} m/s off (bound {bound:g} m/s); {change}: "
        "a fixed point of the map on every coordinate but the fixed xdot **"
    )


def fixed_point_table(
    fp: FixedPoint,
    bound: float = DEFAULT_MAX_SPEED_MISMATCH,
    units: dict | None = None,
    parameter_units: dict | None = None,
) -> str:
    """Table II (full apex state, ``units`` by coordinate, to the digits that are reproducible),
    the free parameters, the passive-cycle verdict, Table III (eigenvalues) and the cycle's
    measures."""
    units, parameter_units = units or {}, parameter_units or {}
    lines = ["fixed point at apex (Table II layout)"]
    lines += [
        f"  {n:>9} = {_state(v)} {units.get(n, '')}".rstrip() for n, v in zip(fp.state_names, fp.full_state)
    ]
    for name, value in fp.parameters.items():
        lines.append(
            f"  {name:>9} = {value:.8g} {parameter_units.get(name, '')}  (free parameter; {_change(fp, name)})"
        )
    lines.append(
        f"  residual max|P(x*) - x*| = {fp.residual_check:.2e} ({fp.newton.status}, {fp.newton.nit} Newton iterations)"
    )
    lines.append(_verdict(fp, bound))
    mono = fp.monodromy
    if mono is not None and not mono.success:
        lines.append(f"monodromy matrix DP not computed: {mono.message}")
    if fp.eigen is not None:
        lines += _eigen_lines(fp)
    if fp.measures is not None:
        lines += _cycle_lines(fp)
    return "\n".join(lines)


def _eigen_lines(fp: FixedPoint) -> list[str]:
    """Table III layout: eigenvalues with error estimates, the energy one, the verdict."""
    lines = []
    method = "fd" if fp.monodromy is None else fp.monodromy.method
    ref = "the same with 10 eps" if method == "fd" else "central differences"
    lines.append(
        f"eigenvalues of the monodromy matrix DP by {method} (Table III layout, largest magnitude first; "
        f"+- distance to {ref})"
    )
    for i, (v, e) in enumerate(zip(fp.eigen.values, fp.eigen.errors)):
        tag = (
            f"  <- energy direction (alignment {fp.eigen.energy_alignment:.6f})"
            if i == fp.eigen.energy_index
            else ""
        )
        lines.append(f"  {_eig(v):>22}  +- {e:.1e}{tag}")
    others = [abs(v) for i, v in enumerate(fp.eigen.values) if i != fp.eigen.energy_index]
    word = "stable" if fp.eigen.stable else "unstable"
    lines.append(f"  stability: {word} (largest |eigenvalue| besides the energy one: {max(others):.4g})")
    return lines


def _cycle_lines(fp: FixedPoint) -> list[str]:
    """The cycle's losses, speed mismatch, times, angles, leg length, GRF and survival."""
    m = fp.measures
    lines = []
    lines.append("cycle")
    lines.append(
        f"  energy change {m.energy_change:.4e} J = impact {m.impact_loss:.4e} J + liftoff {m.liftoff_loss:.4e} J"
    )
    lines.append(
        f"  speed after one cycle {m.speed_mismatch:+.3e} m/s from the fixed point's (a periodic gait has 0)"
    )
    lines.append(f"  period {m.period:.5f} s: stance {m.stance_time:.5f} s, flight {m.flight_time:.5f} s")
    lines.append(
        f"  leg angle theta+phi at touchdown {m.touchdown_leg_angle:.5f} rad, at liftoff {m.liftoff_leg_angle:.5f} rad"
    )
    lines.append(f"  minimum leg length {m.min_leg_length:.5f} m")
    flag = "  ** NEGATIVE: the ground would have to pull **" if m.min_grf_z < 0 else ""
    lines.append(
        f"  minimum vertical GRF in stance {m.min_grf_z:.4g} N, negative for {m.negative_grf_time:.3g} s{flag}"
    )
    lines.append(
        "  (bilateral contact: the map's stance accepts any force; the minimum says whether it pulls)"
    )
    fall = "no fall" if fp.fall_reason is None else f"then {fp.fall_reason}"
    lines.append(f"  forward simulation from x*: {fp.steps_survived} step(s) (cap {SURVIVAL_CAP}), {fall}")
    return lines


def parameter_lines(values: dict, units: dict, width: int = 100) -> list[str]:
    """Every parameter as ``name = value unit``, wrapped to ``width`` columns."""
    items = [
        f"{k} = {v:g}{' ' + units[k] if units.get(k) else ''}" if not isinstance(v, str) else f"{k} = {v}"
        for k, v in values.items()
    ]
    lines, line = [], "  parameters:"
    for item in items:
        if len(line) + len(item) + 2 > width:
            lines.append(line + ",")
            line = "   "
        line += (" " if line.endswith(":") or line == "   " else ", ") + item
    return lines + [line]


def gait_table(result: GaitResult) -> str:
    """The whole report of :func:`~hopper_pin.gaits.find_gait` for stdout."""
    head = [f"model {result.model} ({result.source}); speed {result.settings['speed']:g} m/s"]
    head += parameter_lines(result.parameters, result.units)
    head.append(result.message)
    if not result.fixed_points:
        head.append("tried:")
        head += [
            f"  {t['origin']:>6} from [{', '.join(_num(v) for v in t['start'])}]: {t['status']} ({t['message']})"
            for t in result.tried
        ]
        return "\n".join(head)
    body = []
    for i, fp in enumerate(result.fixed_points, 1):
        if len(result.fixed_points) > 1:
            body.append(f"--- fixed point {i} of {len(result.fixed_points)} ---")
        bound = result.settings.get("max_speed_mismatch", DEFAULT_MAX_SPEED_MISMATCH)
        body.append(fixed_point_table(fp, bound, result.state_units, result.units))
    return "\n".join(head + body)


def simulation_table(sim: Simulation, dyn: Dynamics, rtol: float, atol: float) -> str:
    """Each apex of a simulation (state and energy, J) and each step's losses (J) and times (s)."""
    hopper = dyn.hopper
    names = hopper.layout.section_names
    lines = [
        f"model {hopper.name} ({hopper.source}); rtol {rtol:g}, atol {atol:g}",
        f"{'apex':>5} " + " ".join(f"{n:>11}" for n in names) + f" {'energy J':>12}",
    ]
    for i, a in enumerate(sim.apexes):
        lines.append(f"{i:>5} " + " ".join(f"{v:>11.5g}" for v in a) + f" {apex_energy(dyn, a):>12.6f}")
    lines.append(
        f"{'step':>5} {'impact J':>12} {'liftoff J':>12} {'apex dE J':>12} {'stance s':>10} {'flight s':>10}"
    )
    for i, s in enumerate(sim.steps, 1):
        d_e = s.apex.energy_after - apex_energy(dyn, s.apex_before)
        lines.append(
            f"{i:>5} {s.impact_loss:>12.4e} {s.liftoff_loss:>12.4e} {d_e:>12.4e} {s.stance_time:>10.5f} {s.flight_time:>10.5f}"
        )
    lines.append(sim.message)
    return "\n".join(lines)
