"""One phase integrated as :func:`scipy.integrate.solve_ivp` integrates it (its solver's steps, the
guards checked at each accepted point, the first crossing located on the step's dense output by
Brent's method) and, beyond it, the minima of a guard with a ``rate`` watched between the points:
where the rate rises through 0 within a step, the minimum is located on that step's dense output,
and a minimum below 0 fires the guard at its crossing before it, where the phase stops.

The compiled core walks the same loop (``engine/_core/core.cpp``, ``integrate_with``), so that
both engines take the same steps, evaluations and events. Times in s.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import scipy.integrate
from scipy.integrate import OdeSolution
from scipy.optimize import brentq

from hopper_pin.hybrid.guards import Guard

EPS = np.finfo(float).eps
"""solve_ivp's event tolerance is ``4 EPS`` in time, absolute and relative."""


@dataclass(frozen=True)
class PhaseSolution:
    """A phase integrated by :func:`solve_phase`: the solver's points ``t`` (the last the phase's
    end) and states ``y`` (size, len(t)); ``exit`` the position of the guard that ended it and
    ``t_exit``, ``y_exit`` there (None where it did not: ``status`` 0 the time bound, -1 the solver
    failed with ``message``); ``lows`` the states at the watched guards' minima located before
    the end; ``sol`` the dense output where asked; ``nfev`` the right-hand side evaluations."""

    t: np.ndarray
    y: np.ndarray
    exit: int | None
    t_exit: float | None
    y_exit: np.ndarray | None
    lows: tuple[np.ndarray, ...]
    sol: OdeSolution | None
    nfev: int
    status: int
    message: str


def _crossing(f: Callable[[float], float], a: float, b: float) -> float:
    return float(brentq(f, a, b, xtol=4 * EPS, rtol=4 * EPS))


def solve_phase(
    fun: Callable[[float, np.ndarray], np.ndarray],
    t0: float,
    y0: np.ndarray,
    t_bound: float,
    guards: Sequence[Guard],
    *,
    method: str = "DOP853",
    rtol: float,
    atol: float,
    dense: bool = False,
    size: int | None = None,
) -> PhaseSolution:
    """Integrate ``fun`` from ``(t0, y0)`` to the first of ``guards`` crossed in its direction
    (each ends the phase), or ``t_bound``, by the scipy solver ``method``; the guards see the first
    ``size`` entries of the integrated vector (all where None: the variational equations carry
    more). ``dense`` keeps every step's dense output."""
    solver = getattr(scipy.integrate, method)(fun, t0, y0, t_bound, rtol=rtol, atol=atol)

    def seen(z: np.ndarray) -> np.ndarray:
        return np.ascontiguousarray(z if size is None else z[:size])

    watch = [(i, g) for i, g in enumerate(guards) if g.rate is not None]
    direction = np.array([g.direction for g in guards], dtype=float)
    g = np.array([guard.value(seen(y0)) for guard in guards])
    rate = [guard.rate(seen(y0)) for _, guard in watch]  # type: ignore[misc]
    ts, ys, interpolants, lows = [t0], [np.asarray(y0, dtype=float)], [], []
    status, message, hit = None, "", None
    while status is None:
        message = solver.step() or ""
        if solver.status == "failed":
            status = -1
            break
        if solver.status == "finished":
            status = 0
        t_old, t, y = solver.t_old, solver.t, solver.y
        sol = solver.dense_output() if dense else None
        if dense:
            interpolants.append(sol)
        g_new = np.array([guard.value(seen(y)) for guard in guards])
        up, down = (g <= 0) & (g_new >= 0), (g >= 0) & (g_new <= 0)
        active = np.nonzero(
            (up & (direction > 0)) | (down & (direction < 0)) | ((up | down) & (direction == 0))
        )[0]
        if active.size:
            sol = sol or solver.dense_output()
            hit = min(
                (_crossing(lambda s, i=i, sol=sol: guards[i].value(seen(sol(s))), t_old, t), int(i))
                for i in active
            )
        for k, (i, guard) in enumerate(watch):
            new = guard.rate(seen(y))  # type: ignore[misc]
            if rate[k] <= 0 <= new:
                sol = sol or solver.dense_output()
                at = _crossing(lambda s, guard=guard, sol=sol: guard.rate(seen(sol(s))), t_old, t)  # type: ignore[misc]
                if hit is None or at < hit[0]:
                    low = seen(sol(at))
                    lows.append(low)
                    if guard.value(low) < 0.0 and g[i] >= 0.0:
                        hit = (
                            _crossing(lambda s, guard=guard, sol=sol: guard.value(seen(sol(s))), t_old, at),
                            i,
                        )
            rate[k] = new
        if hit is not None:
            status, t = 1, hit[0]
            y = sol(t)
        g = g_new
        if len(ts) > 1 and ts[-1] == t and dense:
            interpolants.pop()
        else:
            ts.append(t)
            ys.append(np.asarray(y, dtype=float))
    t_exit, y_exit = (None, None) if hit is None else (hit[0], np.asarray(ys[-1]).copy())
    return PhaseSolution(
        np.array(ts), np.array(ys).T, None if hit is None else hit[1], t_exit, y_exit, tuple(lows),
        OdeSolution(ts, interpolants) if dense and interpolants else None, int(solver.nfev), status, message,
    )  # fmt: skip
