"""The state vector, written once: names, indices and the apex (Poincare section) reduction.

Full state ``y = [q, v]`` with ``q = [x, z, theta, phi, l]`` (m, m, rad, rad, m) and
``v = [xdot, zdot, thetadot, phidot, ldot]``. ``(x, z)`` is the trunk CoM (= robot CoM),
``theta`` the trunk pitch, ``phi`` the hip angle (leg relative to trunk), ``l`` the leg length
from hip to foot. Angles are counter-clockwise with x forward and z up (DESIGN.md).

The reduced apex state is ``[z, theta, phi, xdot, thetadot, phidot]``: at apex ``zdot = 0``,
``l = l0``, ``ldot = 0``, and ``x`` is cyclic.
"""

from __future__ import annotations

import numpy as np

Q_NAMES = ("x", "z", "theta", "phi", "l")
V_NAMES = ("xdot", "zdot", "thetadot", "phidot", "ldot")
STATE_NAMES = Q_NAMES + V_NAMES
REDUCED_NAMES = ("z", "theta", "phi", "xdot", "thetadot", "phidot")

NQ = len(Q_NAMES)
X, Z, THETA, PHI, L = range(NQ)
XDOT, ZDOT, THETADOT, PHIDOT, LDOT = (NQ + i for i in range(NQ))
REDUCED_INDEX = tuple(STATE_NAMES.index(name) for name in REDUCED_NAMES)


def reduced_index(name: str) -> int:
    """Position of ``name`` in the reduced apex state; ValueError naming the valid ones."""
    if name not in REDUCED_NAMES:
        raise ValueError(f"unknown apex coordinate {name!r}; expected one of {', '.join(REDUCED_NAMES)}")
    return REDUCED_NAMES.index(name)


def full_from_apex(apex: np.ndarray, l0: float, x: float = 0.0) -> np.ndarray:
    """Full state (10,) at apex from the reduced apex state (6,): zdot = 0, l = l0, ldot = 0."""
    apex = np.asarray(apex, dtype=float)
    if apex.shape != (len(REDUCED_NAMES),):
        raise ValueError(f"apex state must have 6 entries {REDUCED_NAMES}, got shape {apex.shape}")
    y = np.zeros(len(STATE_NAMES))
    y[list(REDUCED_INDEX)] = apex
    y[X] = x
    y[L] = l0
    return y


def apex_from_full(y: np.ndarray) -> np.ndarray:
    """Reduced apex state (6,) from a full state (10,)."""
    return np.asarray(y, dtype=float)[list(REDUCED_INDEX)].copy()


def parse_apex(text: str, what: str = "--apex") -> np.ndarray:
    """Parse ``"z,theta,phi,xdot,thetadot,phidot"``; ValueError naming ``what`` otherwise."""
    parts = [p for p in text.replace(" ", "").split(",") if p != ""]
    try:
        values = np.array([float(p) for p in parts])
    except ValueError:
        values = None
    if values is None or values.shape != (6,) or not np.all(np.isfinite(values)):
        raise ValueError(
            f"{what}: expected six finite numbers z,theta,phi,xdot,thetadot,phidot, got {text!r}"
        )
    return values
