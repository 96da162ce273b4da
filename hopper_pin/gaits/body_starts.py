"""Where a body's gait search starts: the given state, the file's stored start, or a scan.

:func:`search_start` reads the start from the options and the file's ``<hopper:guess>``;
:func:`search_body_gait` runs Newton (``find_body_gait``) from it and, where that finds no cycle
and no start was given, from the best states of a scan of the section (:func:`scan_body`).

A body's section state has from two coordinates (a point mass's apex: ``z``, ``xdot``) to a
dozen, so the scan is no grid but a scrambled Sobol sequence (``scipy.stats.qmc.Sobol``, a fixed
seed: the same points on every run) of ``points`` states in a box over the section's unknown
coordinates. Each is put on the section by the map's start (``StrideMap.start``: the held legs
at their hold, the section's foot on the ground, the rates projected by its impact) and ranked
by the fixed-point equations' residual ``max|P(s) - s|`` (``SectionEquations``), the better of
the point's and its image's (``s`` with the equations' rows replaced by ``P(s)``'s: one stride
more, which lands on the states the map returns, such as a walker's both feet on the ground).
Where the energy is held, each state's speed ``xdot`` is the forward root of the energy's
equation (kinetic energy is quadratic in the rates, the start's projection linear in them); a
state that has more energy at ``xdot = 0``, or whose root is not forward, is left out. Where a
free parameter is sought, the scan ranks by the equations Newton solves (one held coordinate's
more); where every coordinate is held, it is one state.

The box is scaled by the body's standing height ``h`` (m: the base's height with every joint
at its spring's rest and the held legs at their hold, the lowest foot on the ground), by
``v = sqrt(g h)`` (m/s) and by ``w = sqrt(g / h)`` (rad/s):

* ``z`` on the apex: ``1.02 h`` to ``1.5 h`` (on a stance section the start sets it);
* ``theta``: +-0.3 rad; a revolute joint: its rest +-0.5 rad; a prismatic joint: ``0.7`` to
  ``1.0`` times its rest length (+-0.1 ``h`` about a rest of 0);
* ``xdot``: 0 to ``2 v``; ``zdot`` (stance sections): +-0.5 ``v``; ``thetadot`` and revolute
  joints' rates: +-``w``; prismatic joints' rates: +-0.5 ``v``.

Chunks of states go to an ``executor`` when one is given, each rebuilt there from the body's
parsed file and overrides (no xacro runs again); the result does not depend on the executor.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from concurrent.futures import Executor
from dataclasses import dataclass, replace
from functools import partial

import numpy as np
from scipy.stats import qmc

from hopper_pin.dynamics.contacts import ContactDynamics
from hopper_pin.errors import InputError
from hopper_pin.gaits.body_gaits import ENERGY, BodyGait, SectionEquations, find_body_gait
from hopper_pin.gaits.starts import Progress, chunked
from hopper_pin.hybrid.sections import Section, Symmetry
from hopper_pin.maps.stride_map import BodySection, StrideMap
from hopper_pin.model.body import Body, Z, body_from_description
from hopper_pin.settings import MAX_SCAN_POINTS, SCAN_CANDIDATES, SCAN_POINTS

SEED = 0
"""The Sobol sequence's scrambling seed (fixed: a scan is reproducible)."""


@dataclass(frozen=True)
class SearchStart:
    """Where a body's search starts: the section, the feet down there, the symmetry, the section
    coordinates held fixed and the start (section state; None: none, a scan finds them)."""

    section: str
    mode: frozenset[str]
    symmetry: str | None
    fix: Mapping[str, float]
    guess: np.ndarray | None
    origin: str = "guess"
    """``guess`` (given), ``stored`` (the file's) or ``scan`` (none)."""


def search_start(
    body: Body,
    section: str | None = None,
    mode: frozenset[str] | None = None,
    symmetry: str | None = None,
    fix: Mapping[str, float] | None = None,
    guess: str | None = None,
    required: bool = True,
) -> SearchStart:
    """The search's start from what is given, the file's stored start (``<hopper:guess>``)
    filling what is not: its section, stance, symmetry and fixed coordinates apply where the
    section is not given or is the same (a given energy replaces its speed, a given speed its
    energy; ``symmetry="none"`` asks for the full stride). InputError naming the option where
    they do not fit, or where there is no start and one is ``required`` (else its ``guess`` is
    None: a scan's to find).
    """
    stored = body.stored_guess(section) or body.stored_guess()
    same = stored is not None and (section is None or section == (stored.section or "apex"))
    element = f"{body.source}: <hopper:guess"
    if section is not None:
        sec = Section.parse(section, body)
    else:
        sec = Section.parse(stored.section if same and stored.section else "apex", body, f"{element} section")
    if mode is None:
        mode = frozenset() if sec.foot is None else frozenset({sec.foot})
        if same and stored.stance:
            mode = frozenset(f.strip() for f in stored.stance.split(","))
            unknown = sorted(mode - set(body.foot_names))
            if unknown:
                raise InputError(
                    f"{element} stance>: {unknown[0]!r} is not a foot; the feet are {', '.join(body.foot_names)}"
                )
    what = "--symmetry"
    if symmetry is None and same and stored.symmetry:
        symmetry, what = stored.symmetry, f"{element} symmetry"
    if symmetry == "none":
        symmetry = None
    if symmetry is not None:
        Symmetry.parse(symmetry, body, what)
    held = held_values(stored.fix.split(","), f"{element} fix=...>") if same and stored.fix else {}
    given = dict(fix or {})
    if ENERGY in given:
        held.pop("xdot", None)
    if "xdot" in given:
        held.pop(ENERGY, None)
    held.update(given)
    layout = BodySection(body, sec, frozenset(mode))
    for name in held:
        if name != ENERGY:
            try:
                layout.position(name)
            except InputError as exc:
                raise InputError(f"--fix {name}: {exc}") from None
    if guess is not None:
        start, origin = layout.parse(guess, "--guess"), "guess"
    elif same:
        start, origin = layout.parse(stored.text, f"{element} reduced_state=...>"), "stored"
    elif not required:
        start, origin = None, "scan"
    else:
        conditions = ", ".join(f"{k}={v}" for k, v in stored.when) if stored is not None else ""
        where = (
            f" (its stored start is on the section {stored.section or 'apex'}"
            + (f" where {conditions}" if conditions else "")
            + ")"
            if stored is not None
            else ""
        )
        raise InputError(
            f"--guess: {body.source} has no stored start on the section {sec} at these parameters{where}; give --guess "
            f"{','.join(layout.names)}, or a result of hopper find-gait --json (which scans for one)"
        )
    return SearchStart(str(sec), frozenset(mode), symmetry, held, start, origin)


def held_values(items: Iterable[str], where: str) -> dict[str, float]:
    """``NAME=VALUE`` items (section coordinates, or :data:`ENERGY`, held at finite values) as a
    mapping; InputError naming ``where`` and the item where one is malformed."""
    out = {}
    for item in items:
        name, sep, value = item.partition("=")
        try:
            x = float(value)
        except ValueError:
            x = float("nan")
        if not sep or not name.strip() or not np.isfinite(x):
            raise InputError(f"{where}: expected NAME=VALUE with a finite value, got {item[:40]!r}")
        out[name.strip()] = x
    return out


@dataclass(frozen=True)
class BodyScan:
    """A scan's outcome: its section states, best first, and their residuals (``inf`` where the
    stride falls or ends with other feet down, or the state has no forward speed on the held
    energy: its coordinates then NaN)."""

    points: np.ndarray
    residuals: np.ndarray
    names: tuple[str, ...]
    box: Mapping[str, tuple[float, float]]
    """The scanned box by coordinate (its unit), the held ones left out."""


class NoStart(Exception):
    """A scan whose every state falls or ends with other feet down, and no other start: the
    message says so in one line, with a hint where the section may be the wrong one."""


def standing_height(body: Body, mode: frozenset[str] = frozenset()) -> float:
    """The base's height (m) with every joint at its spring's rest, the legs held in ``mode`` at
    their hold and the lowest foot on the ground."""
    dyn = ContactDynamics(body)
    y = dyn.hold(np.concatenate((body.rest_configuration, np.zeros(body.nq))), mode)
    y[Z] = 0.0
    centres = dyn.points(y[: body.nq])[0]
    return -min(float(centres[k, 1]) - f.radius for k, f in enumerate(body.feet))


def scan_box(layout: BodySection, fix: Mapping[str, float]) -> dict[str, tuple[float, float]]:
    """The box of the scan on ``layout``'s unknown coordinates (the module's rules); InputError
    where the body has no standing height above the ground."""
    body = layout.body
    h = standing_height(body, layout.mode)
    if not h > 0:
        raise InputError(
            f"{body.source}: the base stands {h:g} m high with the joints at rest: no scale for a scan; give --guess"
        )
    g = body.gravity
    v, w = float(np.sqrt(g * h)), float(np.sqrt(g / h))
    rest = dict(enumerate(body.rest_configuration))
    apex = layout.section.kind == "apex"
    box: dict[str, tuple[float, float]] = {}
    for i, name in zip(layout.index, layout.names):
        if name in fix or (name == "xdot" and ENERGY in fix):
            continue
        n = body.nq
        j = i % n
        metres = body.q_units[j] == "m"
        if i < n:
            if name == "z":
                box[name] = (1.02 * h, 1.5 * h) if apex else (h, h)
            elif name == "theta":
                box[name] = (-0.3, 0.3)
            elif not metres:
                box[name] = (rest[j] - 0.5, rest[j] + 0.5)
            elif rest[j] > 0:
                box[name] = (0.7 * rest[j], rest[j])
            else:
                box[name] = (rest[j] - 0.1 * h, rest[j] + 0.1 * h)
        elif name == "xdot":
            box[name] = (0.0, 2.0 * v)
        elif name == "zdot":
            box[name] = (-0.5 * v, 0.5 * v)
        elif name == "thetadot":
            box[name] = (-w, w)
        else:
            box[name] = (-0.5 * v, 0.5 * v) if metres else (-w, w)
    return box


def with_held(layout: BodySection, fix: Mapping[str, float], states: np.ndarray) -> np.ndarray:
    """A copy of ``states`` (one section state, or rows of them) with the held coordinates of
    ``fix`` at their values (the held energy aside)."""
    out = np.array(states, dtype=float)
    for name, value in fix.items():
        if name != ENERGY:
            out[..., layout.position(name)] = value
    return out


def sobol_points(layout: BodySection, fix: Mapping[str, float], box: Mapping[str, tuple[float, float]],
                 count: int) -> np.ndarray:  # fmt: skip
    """``count`` section states: the Sobol points in ``box``, the held coordinates at their
    values, every other coordinate 0 (one state where the box is empty: a box of no width)."""
    if not any(hi > lo for lo, hi in box.values()):
        count = 1
    pts = np.zeros((count, layout.size))
    if box:
        unit = qmc.Sobol(len(box), scramble=True, seed=SEED).random_base2(
            max(0, int(np.ceil(np.log2(count))))
        )[:count]
        lo, hi = (np.array(b) for b in zip(*box.values()))
        pts[:, [layout.position(n) for n in box]] = lo + unit * (hi - lo)
    return with_held(layout, fix, pts)


def _on_energy(P: StrideMap, s: np.ndarray, energy: float) -> np.ndarray | None:
    """``s`` with ``xdot`` the forward root of ``E(start(s)) = energy``; None where there is none."""
    i = P.section.position("xdot")

    def at(v: float) -> float:
        t = s.copy()
        t[i] = v
        return P.dyn.energy(P.start(t))

    e0, e1, e_1 = at(0.0), at(1.0), at(-1.0)
    a, b = 0.5 * (e1 + e_1) - e0, 0.5 * (e1 - e_1)
    disc = b * b - 4.0 * a * (e0 - energy)
    if not a > 0 or disc < 0:
        return None
    root = (-b + np.sqrt(disc)) / (2.0 * a)
    if not root > 0:
        return None
    out = s.copy()
    out[i] = root
    return out


def _residuals(description, overrides, search: dict, points: np.ndarray) -> list[tuple[np.ndarray, float]]:
    """The chunk's section states (on the held energy; NaN where there is none) and residuals,
    the better of the state's and its image's, from a body built here."""
    body = body_from_description(description, dict(overrides))
    layout = BodySection(body, Section.parse(search["section"], body), frozenset(search["mode"]))
    symmetry = None if search["symmetry"] is None else Symmetry.parse(search["symmetry"], body)
    P = StrideMap(layout, symmetry=symmetry, **search["options"])
    fix = dict(search["fix"])
    eqs = SectionEquations(layout, fix, points[0], search["free"])
    out = []
    for s in points:
        try:
            s = _on_energy(P, s, fix[ENERGY]) if ENERGY in fix else s
            r = None if s is None else _residual(P, eqs, s)
            image = None if r is None else _image(P, eqs, fix, s, r)
            r_image = None if image is None else _residual(P, eqs, image)
        except (ArithmeticError, np.linalg.LinAlgError, RuntimeError):
            r = r_image = None
        if s is None:
            out.append((np.full(layout.size, np.nan), np.inf))
        elif r is None:
            out.append((s, np.inf))
        elif r_image is not None and np.abs(r_image).max() < np.abs(r).max():
            out.append((image, float(np.abs(r_image).max())))
        else:
            out.append((s, float(np.abs(r).max())))
    return out


def _residual(P: StrideMap, eqs: SectionEquations, s: np.ndarray) -> np.ndarray | None:
    """The equations at ``s`` (None where the stride falls or ends with other feet down)."""
    r = eqs.residual(P, s)
    return r if r is not None and np.isfinite(r).all() else None


def _image(P: StrideMap, eqs: SectionEquations, fix: Mapping[str, float], s: np.ndarray,
           r: np.ndarray) -> np.ndarray | None:  # fmt: skip
    """``s`` with the equations' rows at ``P(s)`` (``r`` their residual), the held coordinates
    at their values and on the held energy (None where it has no such state)."""
    out = s.copy()
    out[eqs.rows] += r
    out = with_held(P.section, fix, out)
    return _on_energy(P, out, fix[ENERGY]) if ENERGY in fix else out


def scan_body(
    layout: BodySection,
    fix: Mapping[str, float] | None = None,
    *,
    symmetry: Symmetry | None = None,
    points: int = SCAN_POINTS,
    free: int = 0,
    options: Mapping[str, object] | None = None,
    executor: Executor | None = None,
    progress: Progress | None = None,
) -> BodyScan:
    """Scan ``layout``'s section for starts: ``points`` section states ranked by residual.

    Parameters
    ----------
    layout : BodySection
        The section and the feet down there.
    fix : Mapping of str to float, optional
        Held section coordinates (their units) and the held energy (``energy``, J).
    symmetry : Symmetry, optional
        The half stride's relabeling; None: the full stride.
    points : int
        How many states (1 to :data:`~hopper_pin.settings.MAX_SCAN_POINTS`; a power of 2 keeps
        the Sobol points balanced; one where every coordinate is held).
    free : int
        The free parameters Newton will seek (0 or 1): each keeps one more held coordinate's
        equation (``SectionEquations``), the scan's ranking too.
    options : Mapping, optional
        ``StrideMap``'s options: ``contact``, ``rtol``, ``atol``, ``backend``.
    executor, progress
        Where chunks of 16 states run (None: here, in turn); ``progress(done, total)``.
    """
    fix = dict(fix or {})
    if not 1 <= points <= MAX_SCAN_POINTS:
        raise InputError(f"points: expected 1 to {MAX_SCAN_POINTS}, got {points}")
    box = scan_box(layout, fix)
    pts = sobol_points(layout, fix, box, points)
    SectionEquations(layout, fix, pts[0], free)  # its errors (what is held, what is free) here, once
    body = layout.body
    search = {
        "section": str(layout.section),
        "mode": sorted(layout.mode),
        "symmetry": None if symmetry is None else str(symmetry),
        "options": dict(options or {}),
        "fix": fix,
        "free": free,
    }
    found = chunked(
        partial(_residuals, body.description, body.overrides, search), pts, 16, executor, progress
    )
    order = np.argsort(np.array([n for _, n in found]), kind="stable")
    return BodyScan(
        np.array([s for s, _ in found])[order], np.array([n for _, n in found])[order], layout.names, box
    )


def search_body_gait(
    body: Body,
    start: SearchStart,
    *,
    points: int = SCAN_POINTS,
    candidates: int = SCAN_CANDIDATES,
    executor: Executor | None = None,
    progress: Progress | None = None,
    **options,
) -> BodyGait:
    """The gait of ``body`` from ``start`` (:func:`search_start`); where that finds no cycle and
    the start was not given (``start.origin`` ``stored`` or ``scan``), from the best distinct
    states of :func:`scan_body` in turn until one finds a cycle (Newton: ``find_body_gait``).

    Parameters
    ----------
    body : Body
    start : SearchStart
        The section, the feet down there, the symmetry, the held coordinates and the start.
    points, candidates : int
        The scan's states; how many of its best Newton starts from at most.
    executor, progress
        Where the scan's chunks run; ``progress(done, total)`` (:func:`scan_body`).
    **options
        ``find_body_gait``'s: ``free``, ``contact``, ``rtol``, ``atol``, ``newton``, ``monodromy``,
        ``max_mismatch``, ``method``, ``backend``.

    Returns
    -------
    BodyGait
        The first cycle, else the attempt that came closest (``closure``); its ``origin`` says
        where its start came from, ``tried`` lists every attempt (the state it started from, the
        held coordinates set), ``scanned`` the scan's states. NoStart where there was no start
        and every state of the scan falls; InputError where no state of it has the held energy.
    """
    if not candidates >= 1:
        raise InputError(f"candidates: expected a whole number >= 1, got {candidates}")
    tried: list[dict] = []
    layout = BodySection(body, Section.parse(start.section, body), start.mode)

    def attempt(origin: str, x0: np.ndarray, residual: float | None = None) -> BodyGait:
        g = find_body_gait(body, x0, section=start.section, mode=start.mode, fix=dict(start.fix),
                           symmetry=start.symmetry, **options)  # fmt: skip
        entry = {"origin": origin, "start": [float(v) for v in with_held(layout, start.fix, x0)], "status": g.status, "nit": g.nit,
                 "closure": g.closure} | ({} if residual is None else {"scan_residual": residual})  # fmt: skip
        tried.append(entry)
        return replace(g, origin=origin)

    best = None if start.guess is None else attempt(start.origin, start.guess)
    scanned = 0
    if (best is None or not best.success) and start.origin != "guess":
        symmetry = None if start.symmetry is None else Symmetry.parse(start.symmetry, body)
        keys = ("contact", "rtol", "atol", "backend")
        found = scan_body(layout, start.fix, symmetry=symmetry, points=points, free=int(bool(options.get("free"))),
                          options={k: options[k] for k in keys if k in options}, executor=executor,
                          progress=progress)  # fmt: skip
        scanned = len(found.points)
        ranked = [(s, r) for s, r in zip(found.points, found.residuals) if np.isfinite(r)]
        error, why = _no_state(layout, start, found)
        if why and best is None:
            raise error(why)
        starts: list[np.ndarray] = []
        for s, r in ranked:
            if len(starts) >= candidates:
                break
            if any(np.allclose(s, t, rtol=1e-9, atol=1e-12) for t in starts):
                continue
            starts.append(s)
            g = attempt("scan", s, float(r))
            if best is None or g.success or (not best.success and g.closure < best.closure):
                best = g
            if g.success:
                break
        if why:
            best = replace(best, message=f"{best.message}; {why}")
    return replace(best, tried=tuple(tried), scanned=scanned)


def _no_state(layout: BodySection, start: SearchStart, found: BodyScan) -> tuple[type[Exception], str]:
    """Why the scan gave no start ("" where it gave one), and the error that says so where there
    is no other start: InputError for a held energy no state reaches, else NoStart."""
    n = len(found.points)
    if np.isfinite(found.residuals).any():
        return NoStart, ""
    if not np.isfinite(found.points).all(axis=1).any():
        return InputError, (
            f"the held energy {start.fix[ENERGY]:g} J: no state of the scan's {n} reaches it with a forward speed "
            "(each has more at xdot = 0): give a higher energy or --guess"
        )
    hint = (
        "; a body that walks has no flight, so no apex: --section touchdown:FOOT or midstance:FOOT"
        if layout.section.kind == "apex"
        else ""
    )
    return (
        NoStart,
        f"no start: every one of the scan's {n} states on the section {layout.section} falls or ends with other feet down{hint}",
    )
