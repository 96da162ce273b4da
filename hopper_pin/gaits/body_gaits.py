"""Gaits of a body with several feet: Newton on the stride map's fixed-point equations, the
monodromy (exact: the variational equations with saltation matrices, ``StrideMap.jacobian``; or
central differences), the multipliers and the footfall sequence.

The unknowns are the section state (``maps/stride_map.py``) without, where ``speed`` is given,
the base's forward speed ``xdot``, whose equation is dropped too: a conservative body's cycles
form families along the energy, and fixing the speed picks one (as the hoppers' search does).
A walker down a slope loses energy at every impact and its cycle is isolated: it is found with
its speed among the unknowns (``speed=None``), and the result says which.

The multipliers are the eigenvalues of the map's Jacobian on the whole section state; those
below :data:`TRIVIAL` in modulus are the section's own (the directions the map's start projects
away, ``stride_map.py``) and are counted apart. A conservative body's family adds a multiplier 1.
Newton's Jacobian is the monodromy's method too; a free parameter's column is always central
differences of the equations in it (two strides). Lengths in m, angles in rad, times in s, energies in J.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from hopper_pin.errors import InputError
from hopper_pin.gaits.footfalls import ContactEvent, Footfalls
from hopper_pin.gaits.gait_names import gait_name
from hopper_pin.gaits.newton_method import (
    Backtracking,
    NewtonStatus,
    counted_central_jacobian,
    iterate,
    least_squares_step,
    solve_step,
)
from hopper_pin.hybrid.body_events import Stride
from hopper_pin.hybrid.sections import Section, Symmetry
from hopper_pin.maps.poincare import central_jacobian
from hopper_pin.maps.stride_map import BodySection, ParameterMaps, StrideMap
from hopper_pin.model.body import Body
from hopper_pin.settings import (
    BODY_MAX_MISMATCH,
    DEFAULT_EPS,
    DEFAULT_MONODROMY,
    MONODROMY_METHODS,
    NewtonOptions,
)

NOT_A_CYCLE = "not_a_cycle"
"""The status of a search whose equations hold but whose whole section state does not come back."""
ENERGY = "energy"
"""The name under which ``fix`` holds the total energy at the section (J)."""
TRIVIAL = 1e-6
"""Multipliers of smaller modulus are the section's own (counted apart, not the gait's)."""


@dataclass(frozen=True)
class BodyGait:
    """A gait of a body: the fixed point of the stride map and what it is.

    ``x`` is the section state (``names``, ``units``); ``fixed`` the section coordinates held at
    their values (the forward speed ``xdot`` among them where it was not an unknown). ``multipliers`` are the nontrivial eigenvalues of
    ``monodromy`` (modulus at least :data:`TRIVIAL`, largest first), ``trivial`` how many others
    it has. ``stride`` is the walk from ``x`` (the half stride with a symmetry); ``footfalls``
    the whole stride's contact sequence.
    """

    body: str
    section: str
    mode: tuple[str, ...]
    symmetry: str | None
    contact: str
    x: np.ndarray
    names: tuple[str, ...]
    units: tuple[str, ...]
    fixed: tuple[str, ...]
    success: bool
    status: str
    message: str
    nit: int
    nfev: int
    residuals: tuple[float, ...]
    closure: float
    """``max|P(x) - x|`` over the whole section state, the fixed coordinates' equations included
    (inf where the stride falls): the gait is periodic where it is small."""
    monodromy: np.ndarray | None
    multipliers: np.ndarray | None
    trivial: int
    method: str
    """How the monodromy and Newton's Jacobian were computed: ``variational`` or ``fd``."""
    period: float
    """The map's period (the half stride's with a symmetry), s."""
    footfalls: Footfalls | None
    energy: float
    """Total energy at the section, J."""
    impact_loss: float
    """Energy the impacts of the map's period change (J, <= 0)."""
    parameters: Mapping[str, float] = field(default_factory=dict)
    """The free parameter's value where one was found (registry name -> value)."""
    stride: Stride | None = field(default=None, repr=False, compare=False)
    origin: str = "guess"
    """Where the search's start came from: ``guess`` (given), ``stored`` (the file's) or ``scan``."""
    tried: tuple[Mapping, ...] = field(default=(), repr=False, compare=False)
    """Every start Newton ran from (``gaits.body_starts.search_body_gait``): its origin, state,
    status, iterations, closure and, for a scan's, its residual there."""
    scanned: int = 0
    """The states a scan ranked (0: no scan)."""

    @property
    def stable(self) -> bool | None:
        """Whether every nontrivial multiplier lies inside the unit circle (a conservative
        family's multiplier 1 aside, within 1e-6); None without a monodromy."""
        if self.multipliers is None:
            return None
        inner = [m for m in self.multipliers if abs(abs(m) - 1.0) > 1e-6 or not self.conservative]
        return bool(all(abs(m) < 1.0 for m in inner))

    @property
    def conservative(self) -> bool:
        return abs(self.impact_loss) < 1e-9 * max(1.0, abs(self.energy))

    @property
    def gait_name(self) -> str:
        return gait_name(self.footfalls) if self.footfalls is not None else "other"


def find_body_gait(
    body: Body,
    guess: np.ndarray,
    *,
    section: Section | str = "apex",
    mode: frozenset[str] | None = None,
    speed: float | None = None,
    fix: Mapping[str, float] | None = None,
    free: str | None = None,
    symmetry: Symmetry | str | None = None,
    contact: str = "unilateral",
    rtol: float = 1e-10,
    atol: float = 1e-12,
    newton: NewtonOptions = NewtonOptions(),
    monodromy: bool = True,
    max_mismatch: float = BODY_MAX_MISMATCH,
    method: str = DEFAULT_MONODROMY,
    backend: str | None = None,
) -> BodyGait:
    """Find the gait of ``body`` near the section state ``guess`` by Newton's method.

    Parameters
    ----------
    body : Body
        The body (``model.body.load_body``).
    guess : numpy.ndarray
        The start on the section, in the order of ``BodySection.names``.
    section : Section or str
        ``apex``, ``touchdown:FOOT`` or ``midstance:FOOT``.
    mode : frozenset of str, optional
        The feet on the ground at the section (default: none on the apex, else the section's).
    speed : float, optional
        The forward speed ``xdot`` at the section (m/s), held fixed; None: an unknown.
    fix : Mapping of str to float, optional
        Further section coordinates held at a value (their equations dropped), such as the
        apex height ``{"z": 1.0}`` of a conservative body with the speed an unknown.
    free : str, optional
        A registry parameter among the unknowns (its value in ``body`` the start), found with
        the gait by the equation of a held coordinate (``SectionEquations``): hold one more.
    symmetry : Symmetry or str, optional
        ``"left=right"``: the map is the half stride and the relabeling.
    contact, rtol, atol, backend : str, float, float, str or None
        ``unilateral`` or ``bilateral`` (``hybrid/strides.py``); the integrator's tolerances; the
        strides' engine (``python``, ``compiled``; None: compiled where it imports).
    newton : NewtonOptions
        Newton's step length, tolerance (on ``max|P(x) - x|``), iterations and difference step.
    monodromy, method : bool, str
        Whether to compute the monodromy and the multipliers at the fixed point; how it and
        Newton's Jacobian are computed: ``variational`` (exact) or ``fd`` (``newton.eps``).
    max_mismatch : float
        The gait counts as found only where the whole section state, the held coordinates'
        equations included, comes back to within this (m, rad, m/s, rad/s): a conservative
        body's dropped ``xdot`` equation also holds ``xdot -> -xdot``.

    Returns
    -------
    BodyGait
        ``success`` where Newton converged and the whole state comes back (``closure``).
    """
    layout, sym = _layout(body, section, mode, symmetry)
    held = dict(fix or {}) | ({} if speed is None else {"xdot": float(speed)})
    start = layout.parse(",".join(repr(float(v)) for v in np.ravel(guess)), "guess")
    eqs = SectionEquations(layout, held, start, 0 if free is None else 1)
    options = {"symmetry": sym, "contact": contact, "rtol": rtol, "atol": atol, "backend": backend}
    maps = ParameterMaps(layout, (free,) if free else (), options)

    def residual(u: np.ndarray) -> np.ndarray | None:
        P = maps.at(u[-1] if free else None)
        return None if P is None else eqs.residual(P, eqs.state(u[: eqs.size]))

    jacobian = _jacobian(method, maps, eqs, residual, free is not None, newton.eps)
    z0 = eqs.base[eqs.unknown]
    u0 = z0 if free is None else np.append(z0, float(body.value(free)))
    square = len(eqs.rows) == len(u0)
    result = iterate(residual, jacobian, u0, tol=newton.tol, max_iter=newton.max_iter,
                     solve=solve_step if square else least_squares_step, rule=Backtracking(newton.rho))  # fmt: skip
    P = maps.at(result.u[-1] if free else None) or maps.at(u0[-1] if free else None)
    return _gait(
        P, eqs, result, monodromy and method, {free: float(result.u[-1])} if free else {}, max_mismatch
    )


def _jacobian(method: str, maps: ParameterMaps, eqs: SectionEquations, residual, free: bool, eps: float):
    """Newton's Jacobian ``u -> (matrix or None, maps taken)`` of the equations ``residual``:
    central differences (``fd``) or the exact one with a free parameter's column by central
    differences."""
    if method not in MONODROMY_METHODS:
        raise InputError(f"--monodromy: expected one of {', '.join(MONODROMY_METHODS)}, got {method!r}")

    def jacobian(u: np.ndarray):
        steps = [eps * max(1.0, abs(v)) for v in u]
        if method == "fd":
            return counted_central_jacobian(residual, u, steps)
        P = maps.at(u[-1] if free else None)
        G = None if P is None else eqs.jacobian(P, eqs.state(u[: eqs.size]))
        if G is None or not free:
            return G, 1
        return with_parameter_column(G, residual, u, steps[-1])

    return jacobian


def with_parameter_column(
    G: np.ndarray, residual, u: np.ndarray, step: float
) -> tuple[np.ndarray | None, int]:
    """``[G | dF/dlam]`` with the last unknown's column by central differences of ``residual``
    (step ``step``, its unit), and the residuals taken; None where one of them falls."""
    column, count = counted_central_jacobian(lambda p: residual(np.append(u[:-1], p)), u[-1:], [step])
    return (None if column is None else np.hstack((G, column))), count


def _layout(body: Body, section: Section | str, mode: frozenset[str] | None,
            symmetry: Symmetry | str | None) -> tuple[BodySection, Symmetry | None]:  # fmt: skip
    """The section's coordinates (the section's foot down where ``mode`` is None) and the symmetry."""
    sec = section if isinstance(section, Section) else Section.parse(section, body)
    if mode is None:
        mode = frozenset() if sec.foot is None else frozenset({sec.foot})
    sym = Symmetry.parse(symmetry, body) if isinstance(symmetry, str) else symmetry
    return BodySection(body, sec, frozenset(mode)), sym


def _gait(P: StrideMap, eqs: SectionEquations, result, monodromy: str | bool, parameters: dict,
          max_mismatch: float) -> BodyGait:  # fmt: skip
    """The gait at Newton's last iterate on the map ``P``: its stride, closure and multipliers
    (``monodromy``: the method, or False for none)."""
    layout, sym = P.section, P.symmetry
    x = eqs.state(result.u[: eqs.size])
    stride = P.stride(x)
    end = P.end_state(stride)
    closure = np.inf if end is None else float(np.abs(end - x).max())
    success, message, status = (
        result.success,
        result.message.replace("the next apex", "the next section"),
        str(result.status),
    )
    if result.status is NewtonStatus.FALLS and P.jacobian_issue and stride.fall is None:
        message = f"no derivative of the map at an iterate: {P.jacobian_issue}"
    change, energy = float(sum(e.energy_change for e in stride.events)), P.dyn.energy(stride.y0)
    conservative = stride.fall is None and abs(change) < 1e-9 * max(1.0, abs(energy))
    if not success and conservative and not eqs.names:
        message += "; a conservative body's gaits form families along the energy: hold its speed (--speed) or its energy (--fix energy=E)"
    if stride.fall is not None:
        message += f" (from the last iterate: {stride.fall.reason}, {stride.fall.message} at t = {stride.fall.t:.4g} s)"
    elif end is None:
        down = ", ".join(sorted(stride.mode1)) or "none"
        message += f" (from the last iterate: the stride ends with the feet {down} down, not the section's)"
    if success and not closure <= max_mismatch:
        success, status = False, NOT_A_CYCLE
        message = f"not a cycle: Newton's equations hold ({message}), but the section state comes back {closure:.3g} off (bound {max_mismatch:g})"
        if "xdot" in eqs.names and not abs(change) < 1e-9:
            message += (
                "; the body loses energy at its impacts, so its speed is no free choice: leave it an unknown"
            )
    D = multipliers = None
    trivial, nfev = 0, result.nfev
    if monodromy and result.status is NewtonStatus.CONVERGED:
        if monodromy == "fd":
            D, _ = central_jacobian(P, x, [DEFAULT_EPS * max(1.0, abs(v)) for v in x])
            nfev += 2 * len(x)
        else:
            D = P.jacobian(x)
            nfev += 1
        if D is None:
            why = (
                P.jacobian_issue
                if monodromy != "fd"
                else "a neighbouring stride of the differences falls or ends with other feet down"
            )
            message += f"; no monodromy: {why}"
        else:
            mu = np.linalg.eigvals(D)
            mu = mu[np.lexsort((-mu.imag, -np.abs(mu)))]  # largest first, a conjugate pair's + first
            multipliers = mu[np.abs(mu) >= TRIVIAL]
            trivial = int(np.sum(np.abs(mu) < TRIVIAL))
    loss = float(sum(e.energy_change for e in stride.events if e.kind == "touchdown"))
    return BodyGait(
        body=P.body.name, section=str(layout.section), mode=P.dyn.ordered(layout.mode),
        symmetry=None if sym is None else str(sym), contact=P.walk.contact, x=x, names=layout.names,
        units=layout.units, fixed=eqs.names, success=success, status=status,
        message=message, nit=result.nit, nfev=nfev, residuals=result.residuals, closure=closure,
        monodromy=D, multipliers=multipliers, trivial=trivial, method=monodromy or "none", period=stride.period,
        footfalls=footfalls(P.body, stride, sym) if end is not None else None,
        energy=energy, impact_loss=loss, parameters=parameters, stride=stride,
    )  # fmt: skip


class SectionEquations:
    """The fixed-point equations ``P(s) - s`` on a section, as many as the unknowns.

    The unknowns are the section coordinates not held in ``fix`` (and ``free`` parameters). Where
    there are more equations than unknowns the held coordinates' equations go, the speed's first:
    a conservative body's energy makes it dependent on the others (a walker's is not, so a walker
    with its speed held is no cycle unless a free parameter takes its equation). Where the energy
    is held, ``E(s) = fix[ENERGY]`` (J) takes the place of the speed's equation, whose coordinate
    is an unknown then.

    Parameters
    ----------
    layout : BodySection
    fix : Mapping of str to float
        Section coordinate (or :data:`ENERGY`) -> value, in the coordinate's unit (J for energy).
    start : numpy.ndarray
        The section state whose unknown entries start the search.
    free : int
        The number of free parameters among the unknowns.
    """

    def __init__(
        self, layout: BodySection, fix: Mapping[str, float], start: np.ndarray, free: int = 0
    ) -> None:
        held = dict(fix)
        self.energy = held.pop(ENERGY, None)
        self.fixed = {layout.position(name): float(v) for name, v in held.items()}
        self.base = np.array(start, dtype=float)
        for i, v in self.fixed.items():
            self.base[i] = v
        self.unknown = [i for i in range(layout.size) if i not in self.fixed]
        self.size = len(self.unknown)
        xdot = layout.position("xdot") if "xdot" in layout.names else None
        self.level = None
        if self.energy is not None:
            if xdot is None or xdot in self.fixed:
                raise InputError("--fix energy: the speed is then an unknown; fix one of them, not both")
            self.level = xdot
        rows = list(range(layout.size))
        for i in sorted(self.fixed, key=lambda i: i != xdot):
            if len(rows) > self.size + free:
                rows.remove(i)
        if len(rows) < self.size + free:
            raise InputError(
                "--free: a free parameter is found by the equation of a held coordinate; hold one more "
                f"(--fix NAME=VALUE, one of {', '.join(layout.names)})"
            )
        self.rows = rows
        self.names = tuple(layout.names[i] for i in sorted(self.fixed)) + (
            (ENERGY,) if self.energy is not None else ()
        )

    def state(self, z: np.ndarray) -> np.ndarray:
        """The section state with the unknowns ``z``."""
        s = self.base.copy()
        s[self.unknown] = z
        return s

    def jacobian(self, P: StrideMap, s: np.ndarray, D: np.ndarray | None = None) -> np.ndarray | None:
        """The equations' exact Jacobian in the unknowns at ``s`` (equations x unknowns): ``DP - I``
        (``D``, else ``StrideMap.jacobian``), the energy's row ``dE(start(s))/ds`` where it is
        held; None where the stride falls."""
        D = P.jacobian(s) if D is None else D
        if D is None:
            return None
        G = D - np.eye(len(s))
        if self.level is not None:
            G[self.level] = P.derivatives.energy_gradient(P.start(s)) @ P.start_jacobian(s)
        return G[np.ix_(self.rows, self.unknown)]

    def residual(self, P: StrideMap, s: np.ndarray) -> np.ndarray | None:
        """The equations at ``s`` on the map ``P`` (None where the stride falls)."""
        out = P(s)
        if out is None:
            return None
        r = out - s
        if self.level is not None:
            r[self.level] = P.dyn.energy(P.start(s)) - self.energy
        return r[self.rows]


def footfalls(body: Body, stride: Stride, symmetry: Symmetry | None = None) -> Footfalls:
    """The footfall sequence of the whole stride: the walk's touchdowns and liftoffs (each
    foot of a simultaneous event its own entry at the same instant), and with a symmetry the
    relabeled second half after it."""
    events = []
    for e in stride.events:
        if e.kind == "touchdown":
            events += [ContactEvent(e.t, "touchdown", f) for f in e.feet]
            events += [ContactEvent(e.t, "liftoff", f) for f in e.released]
        elif e.kind == "liftoff":
            events += [ContactEvent(e.t, "liftoff", f) for f in e.feet]
    t0, t1 = stride.t0, stride.t1
    if symmetry is not None:
        half = t1 - t0
        events += [ContactEvent(e.t + half, e.kind, symmetry.foot(e.foot)) for e in events]
        t1 = t0 + 2 * half
    return Footfalls(body.foot_names, t0, t1, frozenset(stride.mode0), tuple(events))
