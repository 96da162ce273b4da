"""The report of a body's gait: the fixed point on its section, the multipliers and the footfalls."""

from __future__ import annotations

from hopper_pin.gaits.body_gaits import NOT_A_CYCLE, TRIVIAL, BodyGait
from hopper_pin.settings import BODY_MAX_MISMATCH
from hopper_pin.viz.report import STATE_RESOLUTION

METHOD_NAMES = {"variational": "variational equations", "fd": "central differences"}


def _value(v: float) -> str:
    return "0" if abs(v) < STATE_RESOLUTION else f"{v:.8g}"


def _multiplier(m: complex) -> str:
    return f"{m.real:.6g}" if abs(m.imag) < 1e-12 else f"{m.real:.6g}{m.imag:+.6g}j"


def _origin(g: BodyGait) -> str:
    """Where the start came from, and what the scan did."""
    text = {"guess": "the one given", "stored": "the file's stored start", "scan": "a scan's state"}.get(
        g.origin, g.origin
    )
    if not g.scanned:
        return text
    stored = [t for t in g.tried if t["origin"] == "stored"]
    before = f"the file's stored start ({stored[0]['status']}), then " if stored else ""
    scans = sum(t["origin"] == "scan" for t in g.tried)
    if g.success:
        return f"{text} ({before}Newton from the {_ordinal(scans)} best of a scan's {g.scanned} states)"
    scan = (
        f"Newton from the best {scans} of a scan's {g.scanned} states"
        if scans
        else f"a scan of {g.scanned} states"
    )
    return f"no cycle from {before}{scan}; shown: the closest, from {text}"


def _ordinal(k: int) -> str:
    return f"{k}{'th' if 10 <= k % 100 <= 20 else {1: 'st', 2: 'nd', 3: 'rd'}.get(k % 10, 'th')}"


def body_gait_table(g: BodyGait, bound: float = BODY_MAX_MISMATCH) -> str:
    """The gait as text: how it was searched, the fixed point by coordinate with units, whether
    the whole state comes back (to within ``bound``), the multipliers (the section's trivial ones
    counted apart), the period, the energy and its losses, and the footfall sequence with the
    gait's name."""
    map_kind = "half stride, then the relabeling " + g.symmetry if g.symmetry else "full stride"
    lines = [
        f"{g.body}: {g.message} ({g.status})",
        f"  section {g.section}, feet down there: {', '.join(g.mode) or 'none'}; map: {map_kind}; contact {g.contact}",
        f"  held fixed: {', '.join(g.fixed) or 'nothing (the speed is an unknown)'}",
        f"  start: {_origin(g)}",
    ]
    lines += [f"  {name} = {p:.8g}  (found)" for name, p in g.parameters.items()]
    lines.append("fixed point on the section")
    lines += [f"  {n:>14} = {_value(v)} {u}".rstrip() for n, v, u in zip(g.names, g.x, g.units)]
    if g.status not in ("converged", NOT_A_CYCLE):
        lines.append(f"  no fixed point: the last iterate's section state comes back {g.closure:.4g} off")
    elif g.closure <= bound:
        lines.append(
            f"  periodic: the whole section state comes back to within {g.closure:.2e} (bound {bound:g})"
        )
    else:
        lines.append(
            f"  ** NOT A CYCLE: the section state comes back {g.closure:.4g} off (bound {bound:g}) **"
        )
    if "xdot" in g.names and g.x[g.names.index("xdot")] < 0:
        lines.append("  the body moves in -x (backward, or down a slope that rises in +x)")
    if g.multipliers is not None:
        lines.append(
            f"multipliers of the map: {len(g.multipliers)}, and {g.trivial} below {TRIVIAL:g} (the section's own "
            f"directions); monodromy: {METHOD_NAMES.get(g.method, g.method)}"
        )
        lines += [f"  {_multiplier(m)}   |mu| = {abs(m):.6g}" for m in g.multipliers]
        family = " (a conservative body: one multiplier 1 is its family's)" if g.conservative else ""
        lines.append(f"  {'stable' if g.stable else 'unstable'}{family}")
    lines.append(
        f"period {g.period:.6g} s; energy {g.energy:.6g} J at the section; impacts {g.impact_loss:.6g} J per period"
    )
    if g.footfalls is not None:
        duty = ", ".join(f"{f} {d:.3f}" for f, d in g.footfalls.duty_factors.items())
        lines.append(
            f"gait: {g.gait_name}; footfalls over the stride {g.footfalls.sequence} ([the feet down at its start], "
            f"FOOT+ touchdown, FOOT- liftoff, & at once); duty factors {duty}"
        )
    return "\n".join(lines)
