"""Keeping an unstable gait hopping: step-to-step feedback with energy inputs within the step.

Inputs are registry parameters set once per step, at apex (``hip.rest``), right after the
touchdown impact (``hip.rest@touchdown``) or at the bottom of the stance (``leg.rest@bottom``,
``hybrid.Controller``). The latter two change a loaded spring's stored energy at once, linearly
in the change (the hip spring at touchdown by ``-K_h (phi - phi0) delta``, the leg spring at the
bottom by ``-k (l - l0) delta``, with its deflection near the largest), so they can hold the
speed against the losses (a parameter held from apex over a whole step does no work to first
order).

The *controlled cycle* is the gait whose whole state comes back, ``xdot`` included, with the
first input set within the step as the unknown that balances the energy (Newton's method). At it
the step map ``x_{k+1} = P(x_k; u_k)`` is linearized by Richardson-extrapolated central
differences (``A``, ``B``; an input switched within the step is outside the variational
equations), a gain ``K`` comes from discrete LQR or deadbeat pole placement, and
``u_k = u* - K (x_k - x*)`` (clipped to bounds) runs the hopper over uneven ground: the ground
under touchdown ``k`` is ``h_k`` above the first, which by the translation symmetry of the
dynamics is the apex height shifted by ``h_{k-1} - h_k`` (the controller sees the apex height
above the ground of the coming touchdown).

The strongly unstable gaits (multipliers 16-66) leave the linear law's region within millimetres
of apex height. The one-step model-predictive law (:class:`Predictive`, ``mpc``) keeps LQR's cost
but predicts the step with the model: ``u_k`` minimizes ``(x_{k+1} - x*)^T S (x_{k+1} - x*) +
(u_k - u*)^T R (u_k - u*)`` with ``x_{k+1} = P(x_k; u_k)`` simulated and ``S`` the cost to go of
the discrete Riccati equation. On a linear map that minimizer is LQR's ``u* - K (x_k - x*)``, so
the two laws have the same closed-loop multipliers; away from the cycle the prediction is the
model's. Runs use the compiled core where it imports (``hybrid.simulate`` hands it controlled
runs), else the Python path.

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
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg
import scipy.optimize
import scipy.signal

from hopper_pin.control.linear import Controllability, closed_loop_multipliers, controllability, dlqr
from hopper_pin.engine.compiled import backend
from hopper_pin.errors import HopperModelError, InputError
from hopper_pin.hybrid.simulation import simulate
from hopper_pin.maps.poincare import central_jacobian
from hopper_pin.model.hopper import Hopper
from hopper_pin.settings import DEFAULT_INPUTS, LQR_R

AT_TOUCHDOWN, AT_BOTTOM = "@touchdown", "@bottom"
"""Input timings within a step (an input without one is set at apex)."""
RTOL, ATOL = 1e-11, 1e-13
"""Integration tolerances of the controlled cycle and its linearization."""
RUN_RTOL, RUN_ATOL = 1e-9, 1e-11
"""Integration tolerances of closed-loop runs and of the predictive law's predictions."""


def base_name(name: str) -> str:
    """The registry parameter of the input ``name`` (``NAME``, ``NAME@touchdown`` or ``NAME@bottom``)."""
    for timing in (AT_TOUCHDOWN, AT_BOTTOM):
        if name.endswith(timing):
            return name.removesuffix(timing)
    return name


def within_step(name: str) -> bool:
    """Whether the input ``name`` is set within the step (at touchdown or at the bottom), where a
    loaded spring's rest changes the energy."""
    return name != base_name(name)


@dataclass(frozen=True)
class StepInputs:
    """Input names (``NAME`` at apex, ``NAME@touchdown`` right after the impact, ``NAME@bottom``
    at the bottom of the stance) and their bounds (low, high)."""

    names: tuple[str, ...]
    bounds: tuple[tuple[float, float], ...]

    @classmethod
    def parse(
        cls, hopper: Hopper, names: Sequence[str], bounds: Mapping[str, tuple[float, float]] | None = None
    ) -> StepInputs:
        numeric = [k for k, p in hopper.registry.items() if p.numeric and p.field != "speed"]
        out = []
        for name in names:
            if base_name(name) not in numeric:
                raise InputError(
                    f"--inputs {name}: expected NAME, NAME@touchdown or NAME@bottom with NAME one of "
                    f"{', '.join(numeric)}"
                )
            out.append(name)
        if len(set(out)) != len(out) or not out:
            raise InputError(f"--inputs: expected distinct names, got {', '.join(names) or 'none'}")
        b = bounds or {}
        return cls(tuple(out), tuple(b.get(n, (-np.inf, np.inf)) for n in out))

    @property
    def at_bottom(self) -> bool:
        """Whether any input is set at the bottom of the stance (the stance is then split there)."""
        return any(n.endswith(AT_BOTTOM) for n in self.names)

    def split(self, u: np.ndarray) -> tuple[dict[str, float], dict[str, float], dict[str, float]]:
        """``(at apex, at touchdown, at the bottom)`` parameter values of the input vector ``u``."""
        out: tuple[dict[str, float], ...] = ({}, {}, {})
        for name, value in zip(self.names, u):
            i = 1 if name.endswith(AT_TOUCHDOWN) else 2 if name.endswith(AT_BOTTOM) else 0
            out[i][base_name(name)] = float(value)
        return out

    def clip(self, u: np.ndarray) -> np.ndarray:
        low, high = np.array(self.bounds).T
        return np.clip(u, low, high)


def default_bounds(hopper: Hopper, names: Sequence[str]) -> dict[str, tuple[float, float]]:
    """The default bounds of the inputs ``names`` (``NAME`` or ``NAME@touchdown``): a rest angle
    within 0.3 rad of the model's value, a rest length within 10 %, anything else within a
    factor 2."""
    out = {}
    for name in names:
        base = base_name(name)
        v = float(hopper.value(base))
        unit = hopper.units.get(base, "")
        if base.endswith(".rest") and unit == "rad":
            out[name] = (v - 0.3, v + 0.3)
        elif base.endswith(".rest"):
            out[name] = (0.9 * v, 1.1 * v)
        else:
            out[name] = tuple(sorted((0.5 * v, 2.0 * v)))
    return out


class _Fixed:
    """A controller that sets the same inputs every step (the step map at fixed ``u``)."""

    def __init__(self, inputs: StepInputs, u: np.ndarray) -> None:
        self.apex, self.touchdown, self.bottom = inputs.split(u)
        self.at_bottom = self._at_bottom if inputs.at_bottom else None

    def __call__(self, k: int, apex: np.ndarray) -> dict[str, float]:
        return self.apex

    def at_touchdown(self, k: int, y: np.ndarray) -> dict[str, float]:
        return self.touchdown

    def _at_bottom(self, k: int, y: np.ndarray) -> dict[str, float]:
        return self.bottom


@dataclass
class StepFeedback:
    """``u_k = clip(u* - K (x_k - x*))`` computed at each apex; its touchdown and bottom parts are
    applied at that step's touchdown and bottom. ``history`` keeps each step's inputs."""

    inputs: StepInputs
    x: np.ndarray
    u: np.ndarray
    K: np.ndarray
    history: list[np.ndarray] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.at_bottom = self._at_bottom if self.inputs.at_bottom else None

    def __call__(self, k: int, apex: np.ndarray) -> dict[str, float]:
        return self._chosen(self.inputs.clip(self.u - self.K @ (np.asarray(apex, dtype=float) - self.x)))

    def _chosen(self, u: np.ndarray) -> dict[str, float]:
        """Keep the step's inputs ``u``; their part set at apex."""
        self.history.append(u)
        apex, self._touchdown, self._bottom = self.inputs.split(u)
        return apex

    def at_touchdown(self, k: int, y: np.ndarray) -> dict[str, float]:
        return self._touchdown

    def _at_bottom(self, k: int, y: np.ndarray) -> dict[str, float]:
        return self._bottom


@dataclass
class PredictiveFeedback(StepFeedback):
    """:class:`Predictive`'s law as a controller, predicting each step with ``step(x, u)`` (the
    apex one step later, None for a fall) and the cycle's ``B``; ``predicted`` counts the
    simulated steps."""

    step: Callable[[np.ndarray, np.ndarray], np.ndarray | None] | None = None
    B: np.ndarray | None = None
    S: np.ndarray | None = None
    R: np.ndarray | None = None
    max_iter: int = 8
    tol: float = 1e-6
    predicted: int = 0

    def __call__(self, k: int, apex: np.ndarray) -> dict[str, float]:
        x = np.asarray(apex, dtype=float)
        BS = self.B.T @ self.S
        H = BS @ self.B + self.R
        u = self.inputs.clip(self.u - self.K @ (x - self.x))
        good = None
        for _ in range(self.max_iter):
            p = self.step(x, u)
            self.predicted += 1
            if p is None:
                u = (u + (self.u if good is None else good)) / 2
                continue
            good = u
            du = self._bounded_step(H, BS @ (p - self.x) + self.R @ (u - self.u), u)
            u = self.inputs.clip(u + du)
            if np.abs(du).max() < self.tol:
                break
        else:
            u = u if good is None else good
        return self._chosen(u)

    def _bounded_step(self, H: np.ndarray, g: np.ndarray, u: np.ndarray) -> np.ndarray:
        """``argmin 1/2 du^T H du + g^T du`` with ``u + du`` within the bounds (bounded-variable
        least squares on the Cholesky factor of ``H``)."""
        low, high = np.array(self.inputs.bounds).T
        if np.all(np.isinf(low)) and np.all(np.isinf(high)):
            return -np.linalg.solve(H, g)
        L = np.linalg.cholesky(H)
        rhs = -scipy.linalg.solve_triangular(L, g, lower=True)
        return scipy.optimize.lsq_linear(L.T, rhs, bounds=(low - u, high - u), method="bvls").x


@dataclass
class WithinStepFeedback(StepFeedback):
    """:class:`StepFeedback` whose inputs still to come are solved for again at each event of
    ``updates`` (:class:`WithinStepLQR`); ``history`` keeps the inputs applied."""

    updates: tuple[Update, ...] = ()
    keep: list[int] = field(default_factory=list)
    """The state's entries the updates read (all but the base ``x``)."""

    def _update(self, timing: str, y: np.ndarray) -> None:
        for up in self.updates:
            if up.timing == timing:
                u = self.history[-1].copy()
                rest, done = list(up.rest), list(up.set)
                dy = np.asarray(y, dtype=float)[self.keep] - up.y
                u[rest] = self.u[rest] - up.K_y @ dy - up.K_set @ (u[done] - self.u[done])
                self.history[-1] = self.inputs.clip(u)
                _, self._touchdown, self._bottom = self.inputs.split(self.history[-1])

    def at_touchdown(self, k: int, y: np.ndarray) -> dict[str, float]:
        self._update(AT_TOUCHDOWN, y)
        return self._touchdown

    def _at_bottom(self, k: int, y: np.ndarray) -> dict[str, float]:
        self._update(AT_BOTTOM, y)
        return self._bottom


def step_map(hopper: Hopper, inputs: StepInputs, x: np.ndarray, u: np.ndarray, rtol: float = RTOL,
             atol: float = ATOL, dyn=None) -> np.ndarray | None:  # fmt: skip
    """``P(x; u)``: the apex section state one step later with the inputs ``u`` (None: a fall),
    on ``dyn`` (default the backend's dynamics of ``hopper``)."""
    sim = _one_step(backend()(hopper) if dyn is None else dyn, x, _Fixed(inputs, u), rtol, atol)
    return None if sim is None else sim.apexes[-1]


def _one_step(dyn, x: np.ndarray, controller: _Fixed, rtol: float, atol: float):
    """One simulated step from the apex ``x`` under ``controller``, None for a fall."""
    try:
        sim = simulate(dyn, x, 1, rtol=rtol, atol=atol, controller=controller)
    except HopperModelError:  # an input value the model refuses (a leg too short, ...)
        return None
    return sim if sim.success else None


@dataclass(frozen=True)
class ControlledCycle:
    """The gait whose whole state comes back under the inputs ``u`` (``x`` section state)."""

    x: np.ndarray
    u: np.ndarray
    residual: float
    """``max|P(x; u) - x|`` over every section coordinate."""
    nit: int


def controlled_cycle(hopper: Hopper, x0: np.ndarray, inputs: StepInputs, tol: float = 1e-10,
                     max_iter: int = 20) -> ControlledCycle:  # fmt: skip
    """Newton's method for ``P(x; u) = x`` with ``xdot`` held at ``x0``'s, the other section
    coordinates and the first input set within the step (at touchdown or at the bottom) unknown
    (every other input at the model's value). InputError if there is no such input or Newton
    fails."""
    layout = hopper.layout
    k = layout.index("xdot")
    free = [i for i in range(layout.section_size) if i != k]
    td = [i for i, n in enumerate(inputs.names) if within_step(n)]
    if not td:
        raise InputError(
            "--inputs: the controlled cycle needs an input within the step (e.g. hip.rest@touchdown "
            "or leg.rest@bottom)"
        )
    u0 = np.array([float(hopper.value(base_name(n))) for n in inputs.names])
    j = td[0]

    def unpack(w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        x = np.array(x0, dtype=float)
        x[free] = w[:-1]
        u = u0.copy()
        u[j] = w[-1]
        return x, u

    def residual(w: np.ndarray) -> np.ndarray | None:
        x, u = unpack(w)
        value = step_map(hopper, inputs, x, u)
        return None if value is None else value - x

    w = np.append(np.asarray(x0, dtype=float)[free], u0[j])
    for it in range(max_iter + 1):
        r = residual(w)
        if r is None:
            raise InputError("controlled cycle: the hopper falls from the start (no cycle nearby)")
        if np.abs(r).max() < tol:
            x, u = unpack(w)
            return ControlledCycle(x, u, float(np.abs(r).max()), it)
        if it == max_iter:
            break
        J, _ = central_jacobian(residual, w, 1e-6)
        if J is None:
            raise InputError("controlled cycle: a finite-difference point falls")
        w = w - np.linalg.lstsq(J, r, rcond=None)[0]
    raise InputError(
        f"controlled cycle: Newton did not converge in {max_iter} iterations (residual {np.abs(r).max():.1e})"
    )


def _richardson(f, w: np.ndarray, h: float) -> np.ndarray | None:
    (fine, _), (coarse, _) = central_jacobian(f, w, h), central_jacobian(f, w, 2 * h)
    return None if fine is None or coarse is None else (4 * fine - coarse) / 3


@dataclass(frozen=True)
class EventState:
    """The state where within-step inputs are set (``timing``: ``@touchdown``, right after the
    impact, or ``@bottom``) along the controlled cycle, ``y`` (the full state in the order of
    ``layout.names`` without the base ``x``, which the dynamics do not depend on), and its
    derivatives ``Y = dy/dx`` and ``Yu = dy/du`` with respect to the apex state and the inputs."""

    timing: str
    y: np.ndarray
    Y: np.ndarray
    Yu: np.ndarray


@dataclass(frozen=True)
class StepLinearization:
    """``x_{k+1} - x* = A (x_k - x*) + B (u_k - u*)`` at the controlled cycle, and the states at
    the events within the step where inputs are set (:class:`EventState`, in step order)."""

    cycle: ControlledCycle
    inputs: StepInputs
    A: np.ndarray
    B: np.ndarray
    events: tuple[EventState, ...] = ()


class _Recording(_Fixed):
    """:class:`_Fixed`, keeping the state at touchdown (after the impact) and at the bottom."""

    def __init__(self, inputs: StepInputs, u: np.ndarray) -> None:
        super().__init__(inputs, u)
        self.states: dict[str, np.ndarray] = {}

    def at_touchdown(self, k: int, y: np.ndarray) -> dict[str, float]:
        self.states[AT_TOUCHDOWN] = np.array(y, dtype=float)
        return self.touchdown

    def _at_bottom(self, k: int, y: np.ndarray) -> dict[str, float]:
        self.states[AT_BOTTOM] = np.array(y, dtype=float)
        return self.bottom


def _state_entries(hopper: Hopper) -> list[int]:
    """The entries of the full state that the event states keep: all but the base ``x``."""
    return [i for i, n in enumerate(hopper.layout.names) if n != "x"]


def _timings(inputs: StepInputs) -> tuple[str, ...]:
    """The events within the step where the inputs' states are kept: touchdown always (every
    controlled cycle has an input within the step), the bottom where an input is set there."""
    return (AT_TOUCHDOWN, AT_BOTTOM) if inputs.at_bottom else (AT_TOUCHDOWN,)


def _step_and_events(
    hopper: Hopper, inputs: StepInputs, x: np.ndarray, u: np.ndarray, dyn
) -> np.ndarray | None:
    """``P(x; u)`` followed by the states at the events of ``_timings`` without the base ``x``,
    one vector (None: a fall)."""
    rec = _Recording(inputs, u)
    sim = _one_step(dyn, x, rec, RTOL, ATOL)
    if sim is None:
        return None
    keep = _state_entries(hopper)
    return np.concatenate([sim.apexes[-1]] + [rec.states[t][keep] for t in _timings(inputs)])


def linearize_step(
    hopper: Hopper, cycle: ControlledCycle, inputs: StepInputs, h: float = 1e-5
) -> StepLinearization:
    """``A``, ``B`` and the event states' derivatives by Richardson-extrapolated central
    differences (steps ``h`` and ``2h``; each difference one simulated step)."""
    dyn = backend()(hopper)
    n = hopper.layout.section_size
    at = _step_and_events(hopper, inputs, cycle.x, cycle.u, dyn)
    Dx = _richardson(lambda x: _step_and_events(hopper, inputs, x, cycle.u, dyn), cycle.x, h)
    Du = _richardson(lambda u: _step_and_events(hopper, inputs, cycle.x, u, dyn), cycle.u, h)
    if at is None or Dx is None or Du is None:
        raise InputError("linearization: a finite-difference point falls; the cycle is too close to a fall")
    m = len(hopper.layout.names) - 1
    rows = [slice(n + i * m, n + (i + 1) * m) for i in range(len(_timings(inputs)))]
    events = tuple(EventState(t, at[r], Dx[r], Du[r]) for t, r in zip(_timings(inputs), rows))
    return StepLinearization(cycle, inputs, Dx[:n], Du[:n], events)


def linearized(
    hopper: Hopper,
    x: np.ndarray,
    names: Sequence[str] = DEFAULT_INPUTS,
    bounds: Mapping[str, tuple[float, float]] | None = None,
) -> StepLinearization:
    """The inputs ``names`` with ``bounds`` (default :func:`default_bounds`), their controlled cycle
    from the section state ``x`` and the step map's linearization there: what a law is designed
    on."""
    StepInputs.parse(hopper, names)  # the names, before their bounds read the model's values
    inputs = StepInputs.parse(hopper, names, default_bounds(hopper, names) if bounds is None else bounds)
    return linearize_step(hopper, controlled_cycle(hopper, x, inputs), inputs)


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
        poles = 1e-5 * np.arange(1, n + 1)
        with warnings.catch_warnings():  # YT's robustness iteration, not the placement, may stop early
            warnings.simplefilter("ignore", UserWarning)
            K = scipy.signal.place_poles(A, B, poles, method="YT").gain_matrix
    else:
        raise InputError(f"--controller {kind!r}: expected lqr, lqr-within, mpc or deadbeat")
    updates = within_step_updates(lin, S, R) if kind == "lqr-within" else ()
    return Design(kind, K, closed_loop_multipliers(A, B, K), c, S, R if S is not None else None, updates)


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


@dataclass(frozen=True)
class ClosedLoopRun:
    """A closed-loop run over uneven ground: hops survived of those asked, the fall (None if it
    kept hopping), RMS deviation of the apex from the cycle (section units, every coordinate),
    RMS input change per hop, mean energy injected at touchdown per hop (J) and the cycle's
    mechanical energy (J)."""

    hops: int
    survived: int
    fall: str | None
    rms_deviation: float
    rms_input: float
    injected_per_hop: float
    cycle_energy: float
    ground: np.ndarray
    apexes: np.ndarray
    recorded: list = field(default_factory=list)
    """With ``record``: (recorded Simulation, its Dynamics, ground height) per hop, the falling
    one included, in absolute ``x`` from 0 (``z`` from that hop's ground)."""
    touchdown_x: np.ndarray | None = None
    """With ``record``: the contact point's ``x`` at each touchdown (m)."""


def feedback(hopper: Hopper, lin: StepLinearization, K: Law, dyn=None) -> StepFeedback:
    """The controller of the gain ``K`` (``u = u* - K (x - x*)``), of LQR with updates within the
    step, or of the predictive law, whose predictions simulate ``dyn`` (default the backend's
    dynamics) at the runs' tolerances."""
    cycle, inputs = lin.cycle, lin.inputs
    if isinstance(K, WithinStepLQR):
        return WithinStepFeedback(
            inputs, cycle.x, cycle.u, K.K, updates=K.updates, keep=_state_entries(hopper)
        )
    if not isinstance(K, Predictive):
        return StepFeedback(inputs, cycle.x, cycle.u, K)
    dyn = backend()(hopper) if dyn is None else dyn

    def step(x: np.ndarray, u: np.ndarray) -> np.ndarray | None:
        return step_map(hopper, inputs, x, u, RUN_RTOL, RUN_ATOL, dyn)

    return PredictiveFeedback(inputs, cycle.x, cycle.u, K.K, step=step, B=lin.B, S=K.S, R=K.R,
                              max_iter=K.max_iter, tol=K.tol)  # fmt: skip


def run_closed_loop(hopper: Hopper, lin: StepLinearization, K: Law, ground: Sequence[float],
                    start: np.ndarray | None = None, record: bool = False) -> ClosedLoopRun:  # fmt: skip
    """Hop over the ground heights ``ground`` (m, one per touchdown; len = hops) under
    ``u = u* - K (x - x*)`` or the predictive law ``K`` (:func:`feedback`) from the apex ``start``
    (default the cycle's), one simulated step per hop with the ground shift at each apex;
    ``record`` keeps every hop's trajectory (``hopper view --stabilized``)."""
    from hopper_pin.gaits.analysis import apex_energy

    cycle = lin.cycle
    dyn = backend()(hopper)
    iz = hopper.layout.index("z")
    ground = np.asarray(ground, dtype=float)
    law = feedback(hopper, lin, K, dyn)
    x = (cycle.x if start is None else np.asarray(start, dtype=float)).copy()
    apexes, injected, fall = [x.copy()], [], None
    recorded, touchdowns, x0 = [], [], 0.0
    for k, h in enumerate(ground):
        x = x.copy()
        x[iz] += (ground[k - 1] if k else 0.0) - h  # the same apex above a ground h higher
        try:
            sim = simulate(
                dyn, x, 1, rtol=RUN_RTOL, atol=RUN_ATOL, controller=_Once(law, k), record=record, x0=x0
            )
        except HopperModelError as exc:  # the law asked for an input the model refuses
            fall = f"input out of the model's range ({exc})"
            break
        if record:
            step_dyn = type(dyn)(hopper.with_parameters(sim.steps[0].inputs)) if sim.steps else dyn
            recorded.append((sim, step_dyn, float(h)))
        if not sim.success:
            fall = str(sim.fall.reason)
            break
        injected.append(sim.steps[0].injected)
        x = sim.apexes[-1]
        apexes.append(x.copy())
        if record:
            touchdowns.append(
                float(step_dyn.contact_point(sim.steps[0].touchdown.after[: hopper.layout.nq])[0])
            )
            x0 = float(sim.steps[0].apex.after[0])
    apexes = np.array(apexes)
    dev = apexes - cycle.x
    used = np.array(law.history[: len(injected)]) - cycle.u if injected else np.zeros((0, len(cycle.u)))
    return ClosedLoopRun(
        hops=len(ground),
        survived=len(injected),
        fall=fall,
        rms_deviation=float(np.sqrt(np.mean(dev**2))) if len(dev) else 0.0,
        rms_input=float(np.sqrt(np.mean(used**2))) if used.size else 0.0,
        injected_per_hop=float(np.mean(injected)) if injected else 0.0,
        cycle_energy=float(apex_energy(dyn, cycle.x)),
        ground=ground,
        apexes=apexes,
        recorded=recorded,
        touchdown_x=np.array(touchdowns) if record else None,
    )


class _Once:
    """``law`` for one simulated step numbered ``k`` (keeps the history in step order)."""

    def __init__(self, law: StepFeedback, k: int) -> None:
        self.law, self.k = law, k
        self.at_bottom = None if law.at_bottom is None else (lambda _, y: law.at_bottom(k, y))

    def __call__(self, _: int, apex: np.ndarray) -> dict[str, float]:
        return self.law(self.k, apex)

    def at_touchdown(self, _: int, y: np.ndarray) -> dict[str, float]:
        return self.law.at_touchdown(self.k, y)


def ground_profile(hops: int, noise: float = 0.0, step_down: float = 0.0, at: int = 10,
                   seed: int = 0) -> np.ndarray:  # fmt: skip
    """Ground heights under each touchdown (m): independent normal heights of standard deviation
    ``noise`` about a level that drops by ``step_down`` from touchdown ``at`` on."""
    rng = np.random.default_rng(seed)
    h = rng.normal(0.0, noise, hops) if noise > 0 else np.zeros(hops)
    h[at:] -= step_down
    return h


def recovers(hopper: Hopper, lin: StepLinearization, K: Law, ground: np.ndarray, tol: float = 1e-2) -> bool:
    """The hopper keeps hopping over ``ground`` and ends within ``tol`` of the cycle (every
    section coordinate, in its own unit; the apex height measured from the last ground)."""
    run = run_closed_loop(hopper, lin, K, ground)
    return run.fall is None and bool(np.abs(run.apexes[-1] - lin.cycle.x).max() < tol)


def largest_step(hopper: Hopper, lin: StepLinearization, K: Law, up: bool = False, hops: int = 150,
                 high: float = 0.25, resolution: float = 1e-3) -> float:  # fmt: skip
    """The largest single step down (or up) of the ground, at the 10th touchdown, from which the
    hopper recovers (``recovers``: still hopping after ``hops`` hops, within 1e-2 of the cycle);
    bisection to ``resolution`` m, 0 if not even that, ``high`` if that too."""
    sign = -1.0 if up else 1.0

    def ok(h: float) -> bool:
        return recovers(hopper, lin, K, ground_profile(hops, step_down=sign * h))

    if not ok(resolution):
        return 0.0
    lo, hi = resolution, high
    if ok(hi):
        return hi
    while hi - lo > resolution:
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if ok(mid) else (lo, mid)
    return lo


def _basin_point(args) -> bool:
    spec, lin, K, dx, hops = args
    run = run_closed_loop(spec.load(), lin, K, np.zeros(hops), start=lin.cycle.x + dx)
    return run.fall is None and bool(np.abs(run.apexes[-1] - lin.cycle.x).max() < 1e-2)


def basin(hopper: Hopper, lin: StepLinearization, K: Law, dz: float = 0.02, dxdot: float = 0.2,
          points: int = 5, hops: int = 150, executor=None) -> float:  # fmt: skip
    """The fraction of a ``points x points`` grid of apex perturbations (height +-``dz`` m,
    forward speed +-``dxdot`` m/s) from which the closed loop returns within 1e-2 of the cycle in
    ``hops`` hops; on ``executor`` (any concurrent.futures Executor) when given."""
    layout = hopper.layout
    tasks = []
    for a in np.linspace(-dz, dz, points):
        for b in np.linspace(-dxdot, dxdot, points):
            dx = np.zeros(layout.section_size)
            dx[layout.index("z")], dx[layout.index("xdot")] = a, b
            tasks.append((hopper.spec, lin, K, dx, hops))
    results = list(executor.map(_basin_point, tasks)) if executor else [_basin_point(t) for t in tasks]
    return float(np.mean(results))


def passive_loop(hopper: Hopper, x: np.ndarray, inputs: StepInputs) -> tuple[StepLinearization, np.ndarray]:
    """No feedback: the passive gait at ``x`` with every input at the model's value and ``K = 0``
    (``A``, ``B`` are placeholders), for ``run_closed_loop`` to run the hopper open loop."""
    u0 = np.array([float(hopper.value(base_name(n))) for n in inputs.names])
    n, m = hopper.layout.section_size, len(u0)
    lin = StepLinearization(
        ControlledCycle(np.asarray(x, float), u0, float("nan"), 0), inputs, np.eye(n), np.zeros((n, m))
    )
    return lin, np.zeros((m, n))
