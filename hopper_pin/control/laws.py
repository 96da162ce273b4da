"""Laws designed on the step map's linearization: LQR, LQR with updates within the step, the
predictive law and deadbeat.

At the controlled cycle a gain ``K`` comes from discrete LQR or deadbeat pole placement, and
``u_k = u* - K (x_k - x*)`` (clipped to bounds) closes the loop.

The strongly unstable gaits (multipliers 16-66) leave the linear law's region within millimetres
of apex height. The one-step model-predictive law (:class:`Predictive`, ``mpc``) keeps LQR's cost
but predicts the step with the model: ``u_k`` minimizes ``(x_{k+1} - x*)^T S (x_{k+1} - x*) +
(u_k - u*)^T R (u_k - u*)`` with ``x_{k+1} = P(x_k; u_k)`` simulated and ``S`` the cost to go of
the discrete Riccati equation. On a linear map that minimizer is LQR's ``u* - K (x_k - x*)``, so
the two laws have the same closed-loop multipliers; away from the cycle the prediction is the
model's.

LQR with within-step updates (:class:`WithinStepLQR`, ``lqr-within``) keeps LQR's gain at apex
and solves for the inputs still to come again where they are set, right after the impact and at
the bottom, from the state measured there: the step's remainder predicted linearly,
``x_{k+1} - x* = G (y - y*) + F (u_set - u*_set) + B_rest (u_rest - u*_rest)``, and LQR's one-step
cost minimized over ``u_rest``. ``G = A Y^+`` maps the state at the event to the next apex
through ``Y = dy/dx``, the event state's derivative along the cycle (the states at the event
that perturbations of the apex reach; ``G Y = A`` is checked), and ``F`` is what the inputs set
before the event still do. On a linear map the update returns LQR's own input (the rows of the
stationarity condition of one joint minimum), so the closed-loop multipliers are LQR's; away from
the cycle it corrects with what the flight and the compression actually did.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.signal

from hopper_pin.control.cycle import StepLinearization
from hopper_pin.control.inputs import AT_BOTTOM, AT_TOUCHDOWN
from hopper_pin.control.linear import Controllability, closed_loop_multipliers, controllability, dlqr
from hopper_pin.errors import InputError
from hopper_pin.model.hopper import Hopper
from hopper_pin.settings import LQR_R


@dataclass(frozen=True)
class Predictive:
    """The one-step model-predictive law (module docstring): LQR's gain ``K`` gives the first
    guess, then at most ``max_iter`` chord steps, each one simulated step: ``du`` minimizes the
    cost's quadratic model ``1/2 du^T (B^T S B + R) du + (B^T S (P(x; u) - x*) + R (u - u*))^T du``
    (the cycle's ``B``) within the bounds, until ``|du| < tol`` (else the last iterate whose step
    stands); where a predicted step falls, the iterate goes halfway back to the last standing one
    (to ``u*`` while none has stood)."""

    K: np.ndarray
    S: np.ndarray
    R: np.ndarray
    max_iter: int = 8
    tol: float = 1e-6


@dataclass(frozen=True)
class Update:
    """At the event ``timing``, the inputs ``rest`` (indices into the input vector) solved for
    again: ``u_rest = u*_rest - K_y (y - y*) - K_set (u_set - u*_set)``, ``u_set`` the inputs
    ``set`` before the event, ``y`` the state there (:class:`EventState`)."""

    timing: str
    y: np.ndarray
    rest: tuple[int, ...]
    set: tuple[int, ...]
    K_y: np.ndarray
    K_set: np.ndarray


@dataclass(frozen=True)
class WithinStepLQR:
    """LQR's gain ``K`` at apex and its :class:`Update` at each event within the step where inputs
    are set (module docstring)."""

    K: np.ndarray
    updates: tuple[Update, ...]


Law = np.ndarray | Predictive | WithinStepLQR
"""What a closed-loop run takes (:attr:`Design.law`)."""


def within_step_updates(lin: StepLinearization, S: np.ndarray, R: np.ndarray) -> tuple[Update, ...]:
    """The updates that minimize LQR's one-step cost ``e^T S e + (u - u*)^T R (u - u*)`` over the
    inputs still to come at each event of ``lin``, with the next apex's error ``e`` predicted
    from the state there (module docstring). InputError where that state does not determine the
    next apex (``G Y != A`` beyond 1e-6 relative)."""
    names = lin.inputs.names
    later = {AT_TOUCHDOWN: (AT_TOUCHDOWN, AT_BOTTOM), AT_BOTTOM: (AT_BOTTOM,)}
    out = []
    for ev in lin.events:
        rest = tuple(i for i, n in enumerate(names) if n.endswith(later[ev.timing]))
        if not rest:
            continue
        done = tuple(i for i in range(len(names)) if i not in rest)
        U, sv, Vt = np.linalg.svd(ev.Y, full_matrices=False)
        r = int(np.sum(sv > 1e-6 * sv[0]))  # the states the apex reaches; the rest is difference noise
        G = lin.A @ (Vt[:r].T / sv[:r]) @ U[:, :r].T
        mismatch = np.abs(G @ ev.Y - lin.A).max()
        if mismatch > 1e-6 * np.abs(lin.A).max():
            raise InputError(
                f"lqr-within: the state at {ev.timing.removeprefix('@')} does not determine the next apex "
                f"(|G Y - A| = {mismatch:.1e}); use lqr"
            )
        Br = lin.B[:, rest]
        F = lin.B[:, done] - G @ ev.Yu[:, done]
        H = Br.T @ S @ Br + R[np.ix_(rest, rest)]
        K_y = np.linalg.solve(H, Br.T @ S @ G)
        K_set = np.linalg.solve(H, Br.T @ S @ F + R[np.ix_(rest, done)])
        out.append(Update(ev.timing, ev.y, rest, done, K_y, K_set))
    return tuple(out)


@dataclass(frozen=True)
class Design:
    """A law and what it does near the cycle: the gain ``K`` (for ``mpc`` its LQR gain, which is
    its linearization), the closed-loop multipliers of ``A - B K``, the Hautus test, and for
    ``lqr`` and ``mpc`` the cost to go ``S`` of the discrete Riccati equation and the input
    weight ``R``."""

    kind: str
    K: np.ndarray
    multipliers: np.ndarray
    controllability: Controllability
    S: np.ndarray | None = None
    R: np.ndarray | None = None

    updates: tuple[Update, ...] = ()
    """For ``lqr-within``: the updates within the step."""

    @property
    def spectral_radius(self) -> float:
        return float(np.abs(self.multipliers).max())

    @property
    def law(self) -> Law:
        """What :func:`run_closed_loop` takes: the gain, the predictive law for ``mpc``, LQR with
        its updates for ``lqr-within``."""
        if self.kind == "mpc":
            return Predictive(self.K, self.S, self.R)
        return WithinStepLQR(self.K, self.updates) if self.kind == "lqr-within" else self.K


def design(
    lin: StepLinearization, kind: str = "lqr", Q: np.ndarray | None = None, R: np.ndarray | None = None
) -> Design:
    """``lqr`` (``scipy.linalg.solve_discrete_are``; ``Q`` default identity, ``R`` default
    ``LQR_R`` I), ``lqr-within`` (the same gain, updated within the step: :class:`WithinStepLQR`),
    ``mpc`` (the same cost, predicted with the model: :class:`Predictive`) or ``deadbeat`` (every
    closed-loop multiplier placed within 1e-4 of 0)."""
    A, B = lin.A, lin.B
    n, m = B.shape
    c = controllability(A, B)
    S = None
    if kind in ("lqr", "lqr-within", "mpc"):
        if not c.stabilizable:
            raise InputError(f"{kind}: {c.message}")
        R = LQR_R * np.eye(m) if R is None else R
        K, S = dlqr(A, B, np.eye(n) if Q is None else Q, R)
    elif kind == "deadbeat":
        if not c.controllable:
            raise InputError(f"deadbeat: {c.message}")
        K = place_near_zero(A, B)
    else:
        raise InputError(f"--controller {kind!r}: expected lqr, lqr-within, mpc or deadbeat")
    updates = within_step_updates(lin, S, R) if kind == "lqr-within" else ()
    return Design(kind, K, closed_loop_multipliers(A, B, K), c, S, R if S is not None else None, updates)


def place_near_zero(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """The gain ``K`` that places every multiplier of ``A - B K`` within 1e-4 of 0 (the poles
    ``1e-5, 2e-5, ...``; ``scipy.signal.place_poles``, method YT); ``(A, B)`` controllable."""
    poles = 1e-5 * np.arange(1, A.shape[0] + 1)
    with warnings.catch_warnings():  # YT's robustness iteration, not the placement, may stop early
        warnings.simplefilter("ignore", UserWarning)
        return scipy.signal.place_poles(A, B, poles, method="YT").gain_matrix


def gait_sensitivity_norm(lin: StepLinearization, K: np.ndarray, hopper: Hopper) -> float:
    """The gait sensitivity norm (Hobbelen and Wisse 2007) of the closed loop to the ground height:
    the 2-norm over all later steps of the apex height's and the speed's responses to a unit
    step down (m per m, m/s per m), ``sqrt(sum_k |C A_cl^k e_z|^2)`` by the discrete Lyapunov
    equation (infinite for an unstable closed loop)."""
    Acl = lin.A - lin.B @ K
    if np.abs(np.linalg.eigvals(Acl)).max() >= 1:
        return float("inf")
    layout = hopper.layout
    e = np.zeros((Acl.shape[0], 1))
    e[layout.index("z")] = 1.0
    C = np.zeros((2, Acl.shape[0]))
    C[0, layout.index("z")] = C[1, layout.index("xdot")] = 1.0
    W = scipy.linalg.solve_discrete_lyapunov(Acl, e @ e.T)
    return float(np.sqrt(np.trace(C @ W @ C.T)))
