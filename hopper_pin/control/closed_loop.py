"""Closed-loop runs over uneven ground and what they measure: recovery, the largest step, the
basin.

A law runs the hopper over uneven ground: the ground
under touchdown ``k`` is ``h_k`` above the first, which by the translation symmetry of the
dynamics is the apex height shifted by ``h_{k-1} - h_k`` (the controller sees the apex height
above the ground of the coming touchdown).
Runs use the compiled core where it imports (``hybrid.simulate`` hands it controlled
runs), else the Python path.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from hopper_pin.control.controllers import RUN_ATOL, RUN_RTOL, StepFeedback, feedback
from hopper_pin.control.cycle import StepLinearization
from hopper_pin.control.laws import Law
from hopper_pin.engine.compiled import backend as dynamics_class
from hopper_pin.errors import HopperModelError
from hopper_pin.gaits.analysis import apex_energy
from hopper_pin.hybrid.simulation import simulate
from hopper_pin.model.hopper import Hopper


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


def run_closed_loop(hopper: Hopper, lin: StepLinearization, K: Law, ground: Sequence[float],
                    start: np.ndarray | None = None, record: bool = False, *,
                    backend: str | None = None) -> ClosedLoopRun:  # fmt: skip
    """Hop over the ground heights ``ground`` (m, one per touchdown; len = hops) under
    ``u = u* - K (x - x*)`` or the predictive law ``K`` (:func:`feedback`) from the apex ``start``
    (default the cycle's), one simulated step per hop with the ground shift at each apex;
    ``record`` keeps every hop's trajectory (``hopper view --stabilized``); on the engine
    ``backend`` (``compiled.backend_name``)."""
    cycle = lin.cycle
    dyn = dynamics_class(backend)(hopper)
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


def recovers(hopper: Hopper, lin: StepLinearization, K: Law, ground: np.ndarray, tol: float = 1e-2, *,
             backend: str | None = None) -> bool:  # fmt: skip
    """The hopper keeps hopping over ``ground`` and ends within ``tol`` of the cycle (every
    section coordinate, in its own unit; the apex height measured from the last ground)."""
    run = run_closed_loop(hopper, lin, K, ground, backend=backend)
    return run.fall is None and bool(np.abs(run.apexes[-1] - lin.cycle.x).max() < tol)


def largest_step(hopper: Hopper, lin: StepLinearization, K: Law, up: bool = False, hops: int = 150,
                 high: float = 0.25, resolution: float = 1e-3, *, backend: str | None = None) -> float:  # fmt: skip
    """The largest single step down (or up) of the ground, at the 10th touchdown, from which the
    hopper recovers (``recovers``: still hopping after ``hops`` hops, within 1e-2 of the cycle);
    bisection to ``resolution`` m, 0 if not even that, ``high`` if that too."""
    sign = -1.0 if up else 1.0

    def ok(h: float) -> bool:
        return recovers(hopper, lin, K, ground_profile(hops, step_down=sign * h), backend=backend)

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
    spec, lin, K, dx, hops, backend = args
    run = run_closed_loop(spec.load(), lin, K, np.zeros(hops), start=lin.cycle.x + dx, backend=backend)
    return run.fall is None and bool(np.abs(run.apexes[-1] - lin.cycle.x).max() < 1e-2)


def basin(hopper: Hopper, lin: StepLinearization, K: Law, dz: float = 0.02, dxdot: float = 0.2,
          points: int = 5, hops: int = 150, executor=None, *, backend: str | None = None) -> float:  # fmt: skip
    """The fraction of a ``points x points`` grid of apex perturbations (height +-``dz`` m,
    forward speed +-``dxdot`` m/s) from which the closed loop returns within 1e-2 of the cycle in
    ``hops`` hops; on ``executor`` (any concurrent.futures Executor) when given."""
    layout = hopper.layout
    tasks = []
    for a in np.linspace(-dz, dz, points):
        for b in np.linspace(-dxdot, dxdot, points):
            dx = np.zeros(layout.section_size)
            dx[layout.index("z")], dx[layout.index("xdot")] = a, b
            tasks.append((hopper.spec, lin, K, dx, hops, backend))
    results = list(executor.map(_basin_point, tasks)) if executor else [_basin_point(t) for t in tasks]
    return float(np.mean(results))
