"""The derivative of a body's stride: variational equations along the stride, saltation at its events.

Along the recorded stride (``StrideWalk(record=True)``: each mode's dense output) the
sensitivity ``Y = dy/dy0`` follows ``dY/dt = (df/dy)(y(t)) Y`` with the mode's exact flow
Jacobian (``dynamics/contact_derivatives.py``); at each event ``Y+ = S Y-`` with the saltation
matrix ``S = DR + (f+ - DR f-) grad g^T / (grad g . f-)`` of the guard ``g`` whose foot fired and
the reset ``R``:

* touchdown: the impact of its contact set, the hold of that mode and the hold after the feet
  it leaves pulling lift off;
* liftoff: the hold of the mode after it (a massless leg put at its rest or attack angle);
* the section's event, and a touchdown that ends the stride: ``f+ = 0`` (the map stops on the
  section).

A swing foot's becoming ready (``ARM_HEIGHT``, passing the stance feet) changes no state and no
flow: ``S`` is the identity there. Times in s.
"""

from __future__ import annotations

import numpy as np

from hopper_pin.dynamics.contact_derivatives import ContactDerivatives
from hopper_pin.dynamics.derivatives import saltation
from hopper_pin.hybrid.body_events import BodyEvent, Stride
from hopper_pin.hybrid.strides import NoDerivative, StrideWalk

ORDER_TOLERANCE = 1e-8
"""Relative difference between the saltation matrices of two orders of simultaneous touchdowns
below which the map counts as differentiable across their order."""


def stride_sensitivity(
    walk: StrideWalk, stride: Stride, Y0: np.ndarray, *, rtol: float = 1e-10, atol: float = 1e-12
) -> np.ndarray:
    """``Y`` at the stride's end (2n, m) from ``Y0`` at its start (2n, m), for a stride that did
    not fall, recorded by ``walk``; solve_ivp (DOP853) at ``rtol``, ``atol`` per mode."""
    if stride.fall is not None or not stride.pieces:
        raise ValueError("the stride's sensitivity needs a recorded stride that did not fall")
    der = walk.derivatives
    Y = np.array(Y0, dtype=float)
    events = list(stride.events)
    for mode, piece in stride.pieces:
        Y = walk.piece_sensitivity(mode, piece, Y, rtol, atol)
        t1 = float(piece.t[-1])
        if events and abs(events[0].t - t1) <= 1e-12 * max(1.0, abs(t1)):
            event = events.pop(0)
            Y = _jump(der, walk, event, mode, Y, last=not events)
    if events:
        raise NoDerivative(f"the stride's {events[0].kind} at t = {events[0].t:.6g} s ends no recorded piece")
    return Y


def _jump(der: ContactDerivatives, walk: StrideWalk, e: BodyEvent, mode: frozenset[str], Y: np.ndarray,
          last: bool) -> np.ndarray:  # fmt: skip
    """``Y+ = S Y-`` at the event ``e`` that ends ``mode``'s piece (``last``: the stride ends with it)."""
    dyn, y = walk.dyn, e.before
    size = len(y)
    if e.kind == "touchdown" and len(e.feet) > 1 and not e.released:
        return _touchdowns_in_turn(der, walk, e, mode, Y, last)
    if e.kind == "touchdown":
        y2, DR = _impact_reset(der, dyn, y, frozenset(e.impacted))
        DR = der.hold_jacobian(y2, e.mode) @ DR
        grad = der.height_gradient(y, e.trigger)
    elif e.kind == "liftoff":
        DR = der.hold_jacobian(y, e.mode)
        grad = der.normal_force_gradient(y, mode, e.trigger)
    elif e.kind == "apex":
        DR, grad = np.eye(size), der.apex_gradient()
    else:
        DR, grad = np.eye(size), der.midstance_gradient(y, e.feet[0])
    f_plus = np.zeros(size) if last else der.flow(e.after, e.mode)
    return saltation(DR, der.flow(y, mode), f_plus, grad) @ Y


def _touchdowns_in_turn(der: ContactDerivatives, walk: StrideWalk, e: BodyEvent, mode: frozenset[str],
                        Y: np.ndarray, last: bool) -> np.ndarray:  # fmt: skip
    """``S Y`` for feet touching down together (within ``TOUCH_TOLERANCE``) as their touchdowns
    one after the other, each its own guard's saltation and none of them lasting: the derivative
    on the side where the firing foot lands first. The map is differentiable there only where the
    reverse order carries the sensitivities ``Y`` the same way (the saltation matrices need not
    commute off the directions the stride can take) and every foot still comes down when its turn
    comes: NoDerivative otherwise, and where the stride ends with the touchdown (the map is then
    defined on one side of the order only)."""
    if last:
        raise NoDerivative(
            f"the stride ends with {', '.join(e.feet)} touching down together: the map is defined on one side "
            "of their order only"
        )
    first = [e.trigger] + [f for f in e.feet if f != e.trigger]
    SY = _in_turn(der, walk, e, mode, first) @ Y
    other = _in_turn(der, walk, e, mode, first[::-1]) @ Y
    if np.abs(SY - other).max() > ORDER_TOLERANCE * max(1.0, np.abs(SY).max()):
        raise NoDerivative(
            f"the map's derivative differs with the order in which {', '.join(e.feet)} touch down together"
        )
    return SY


def _impact_reset(
    der: ContactDerivatives, dyn, y: np.ndarray, feet: frozenset[str]
) -> tuple[np.ndarray, np.ndarray]:
    """The state after the impact pinning ``feet`` at ``y`` and the hold of that mode
    (``StrideWalk``'s touchdown before any foot it leaves pulling lifts off), and its Jacobian."""
    order = dyn.ordered(feet)
    y1 = dyn.impact(y, order)[0]
    return dyn.hold(y1, feet), der.hold_jacobian(y1, feet) @ der.impact_jacobian(y, order)


def _in_turn(
    der: ContactDerivatives, walk: StrideWalk, e: BodyEvent, mode: frozenset[str], feet: list[str]
) -> np.ndarray:
    """``S`` of the touchdowns of ``feet`` one after the other, at ``e``'s instant."""
    dyn, y = walk.dyn, e.before
    S = np.eye(len(y))
    now = frozenset(mode)
    for foot in feet:
        new = now | {foot}
        y2, DR = _impact_reset(der, dyn, y, new)
        grad, f_minus = der.height_gradient(y, foot), der.flow(y, now)
        if not grad @ f_minus < 0:
            raise NoDerivative(f"{foot} is not coming down when its turn comes among {', '.join(e.feet)}")
        S = saltation(DR, f_minus, der.flow(y2, new), grad) @ S
        y, now = y2, new
    return S
