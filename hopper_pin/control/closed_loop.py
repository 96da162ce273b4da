"""Closed-loop runs over uneven ground and what they measure: recovery, the largest step, the
basin.

A law runs the hopper over uneven ground: the ground
under touchdown ``k`` is ``h_k`` above the first, which by the translation symmetry of the
dynamics is the apex height shifted by ``h_{k-1} - h_k``. The controller measures the apex height
above the ground of the last touchdown (``preview``: of the coming one), under unilateral
contact by default (``hybrid.simulate``'s ``contact``); each input's work is accounted per hop.
Runs use the compiled core where it imports (``hybrid.simulate`` hands it controlled
runs), else the Python path.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from hopper_pin.control.controllers import RUN_ATOL, RUN_RTOL, StepFeedback, feedback
from hopper_pin.control.cycle import StepLinearization
from hopper_pin.control.inputs import AT_BOTTOM, AT_TOUCHDOWN, StepInputs
from hopper_pin.control.laws import Law
from hopper_pin.engine.compiled import backend as dynamics_class
from hopper_pin.errors import HopperModelError
from hopper_pin.gaits.analysis import apex_energy
from hopper_pin.hybrid.events import FallReason
from hopper_pin.hybrid.simulation import PULL_TOLERANCE, simulate
from hopper_pin.model.hopper import Hopper


@dataclass(frozen=True)
class LoopConditions:
    """What a closed-loop run assumes: the ground's ``contact`` (``hybrid.CONTACTS``; default
    ``"unilateral"``: a hop whose stance would start with the ground pulling is the fall
    ``ground_pulls``); whether the controller sees the apex height above the coming touchdown's
    ground (``preview``, which no robot measures) or, by default, above the last touchdown's (the
    start's level before the first); the std of normal noise on every apex coordinate it measures
    (``sensor_noise``, in each coordinate's unit: m, rad, m/s, rad/s; the updates within the step
    read the exact state) and its seed."""

    contact: str = "unilateral"
    preview: bool = False
    sensor_noise: float = 0.0
    seed: int = 0

    @property
    def label(self) -> str:
        """One line for tables and reports."""
        seen = (
            "previewing the coming ground" if self.preview else "measuring from the last touchdown's ground"
        )
        noise = f", sensor noise {self.sensor_noise:g} (seed {self.seed})" if self.sensor_noise else ""
        return f"{self.contact} contact, the controller {seen}{noise}"


@dataclass(frozen=True)
class InputAccount:
    """What one input channel (an input of :class:`StepInputs`, in its own unit) did over the hops
    survived: its RMS change from the cycle's value, its work (J) positive and negative apart, and
    its work per hop (J, one entry per hop survived)."""

    name: str
    rms_change: float
    positive_work: float
    negative_work: float
    work: np.ndarray


@dataclass(frozen=True)
class ClosedLoopRun:
    """A closed-loop run over uneven ground: hops survived of those asked, the fall (None if it
    kept hopping), RMS deviation of the apex from the cycle (section units, every coordinate),
    RMS input change per hop (every input, each in its own unit, summed: see ``accounts``), the
    mean net energy the inputs added per hop (J) and the cycle's mechanical energy (J).

    ``conditions`` say what the numbers assume (the contact, preview, sensor noise); ``distance``
    is the forward distance of the hops survived (m) and ``mass`` the hopper's (kg), for the cost
    of transport.
    """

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
    conditions: LoopConditions = LoopConditions()
    accounts: tuple[InputAccount, ...] = ()
    """Each input channel's changes and work, in the order of the inputs."""
    start_grf_z: np.ndarray = field(default_factory=lambda: np.zeros(0))
    """The least vertical ground force where each hop's stance started (N; after the impact and
    after the changes at touchdown and at the bottom), per hop survived."""
    energy_residual: np.ndarray = field(default_factory=lambda: np.zeros(0))
    """Each hop's energy balance (J): energy at its last apex minus at its first, minus every
    input's work, the impact's and the liftoff's changes; what the integration did not conserve."""
    distance: float = 0.0
    """Forward distance of the hops survived (m)."""
    mass: float = 0.0
    """The hopper's mass (kg), for the cost of transport."""
    gravity: float = 9.81

    @property
    def pulling_hops(self) -> int:
        """Hops survived whose stance started with a negative vertical force (0 under unilateral
        contact, where such a hop is the fall ``ground_pulls``)."""
        return int(np.sum(self.start_grf_z < -PULL_TOLERANCE))

    @property
    def gross_per_hop(self) -> float:
        """The mean positive work of all inputs per hop survived (J)."""
        return sum(a.positive_work for a in self.accounts) / self.survived if self.survived else 0.0

    @property
    def absorbed_per_hop(self) -> float:
        """The mean negative work of all inputs per hop survived (J, <= 0)."""
        return sum(a.negative_work for a in self.accounts) / self.survived if self.survived else 0.0

    @property
    def cost_of_transport(self) -> float:
        """The inputs' positive work over weight times distance (dimensionless; NaN without
        distance)."""
        weight_distance = self.mass * self.gravity * self.distance
        gross = sum(a.positive_work for a in self.accounts)
        return gross / weight_distance if weight_distance > 0 else float("nan")


def run_closed_loop(hopper: Hopper, lin: StepLinearization, K: Law, ground: Sequence[float],
                    start: np.ndarray | None = None, record: bool = False, *,
                    backend: str | None = None, conditions: LoopConditions = LoopConditions()) -> ClosedLoopRun:  # fmt: skip
    """Hop over the ground heights ``ground`` (m, one per touchdown; len = hops) under
    ``u = u* - K (x - x*)`` or the predictive law ``K`` (:func:`feedback`) from the apex ``start``
    (default the cycle's), one simulated step per hop with the ground shift at each apex;
    ``record`` keeps every hop's trajectory (``hopper view --stabilized``); on the engine
    ``backend`` (``compiled.backend_name``).

    ``conditions`` (:class:`LoopConditions`) set the contact and what the controller measures."""
    cycle = lin.cycle
    dyn = dynamics_class(backend)(hopper)
    iz = hopper.layout.index("z")
    ground = np.asarray(ground, dtype=float)
    law = feedback(hopper, lin, K, dyn)
    rng = np.random.default_rng(conditions.seed)
    x = (cycle.x if start is None else np.asarray(start, dtype=float)).copy()
    apexes, steps, fall = [x.copy()], [], None
    recorded, touchdowns, x0, distance = [], [], 0.0, 0.0
    carried = cycle_inputs(lin)
    for k, h in enumerate(ground):
        x = x.copy()
        shift = (ground[k - 1] if k else 0.0) - h
        x[iz] += shift  # the same apex above a ground h higher
        seen = np.zeros(len(x)) if conditions.preview else -np.eye(len(x))[iz] * shift
        if conditions.sensor_noise > 0:
            seen = seen + rng.normal(0.0, conditions.sensor_noise, len(x))
        try:
            sim = simulate(
                dyn, x, 1, rtol=RUN_RTOL, atol=RUN_ATOL, record=record, x0=x0, contact=conditions.contact,
                controller=_Once(law, k, seen, {p: float(hopper.values[p]) for p in carried}), inputs=carried,
            )  # fmt: skip
        except HopperModelError as exc:  # the law asked for an input the model refuses
            fall = f"input out of the model's range ({exc})"
            break
        if record:
            step_dyn = type(dyn)(hopper.with_parameters(sim.steps[0].inputs)) if sim.steps else dyn
            recorded.append((sim, step_dyn, float(h)))
        if not sim.success:
            fall = str(sim.fall.reason) if sim.fall is not None else "no step"
            if sim.fall is not None and sim.fall.reason is FallReason.GROUND_PULLS:
                fall = f"{fall} at hop {k + 1}: {sim.fall.message}"
            break
        steps.append(sim.steps[0])
        carried = dict(sim.steps[0].inputs)
        distance += float(sim.steps[0].apex.after[0]) - x0
        x = sim.apexes[-1]
        apexes.append(x.copy())
        if record:
            touchdowns.append(
                float(step_dyn.contact_point(sim.steps[0].touchdown.after[: hopper.layout.nq])[0])
            )
            x0 = float(sim.steps[0].apex.after[0])
    apexes = np.array(apexes)
    dev = apexes - cycle.x
    used = np.array(law.history[: len(steps)]) - cycle.u if steps else np.zeros((0, len(cycle.u)))
    return ClosedLoopRun(
        hops=len(ground),
        survived=len(steps),
        fall=fall,
        rms_deviation=float(np.sqrt(np.mean(dev**2))) if len(dev) else 0.0,
        rms_input=float(np.sqrt(np.mean(used**2))) if used.size else 0.0,
        injected_per_hop=float(np.mean([s.injected for s in steps])) if steps else 0.0,
        cycle_energy=float(apex_energy(dyn, cycle.x)),
        ground=ground,
        apexes=apexes,
        recorded=recorded,
        touchdown_x=np.array(touchdowns) if record else None,
        conditions=conditions,
        accounts=_accounts(lin.inputs, steps, used),
        start_grf_z=np.array([s.start_grf_z for s in steps], dtype=float),
        energy_residual=np.array([s.energy_residual for s in steps], dtype=float),
        distance=distance,
        mass=hopper.total_mass,
        gravity=hopper.gravity,
    )


def cycle_inputs(lin: StepLinearization) -> dict[str, float]:
    """The parameters in force at the controlled cycle's apex: those its hop left (its inputs at
    apex, then at touchdown, then at the bottom, the later over the earlier)."""
    at_apex, at_touchdown, at_bottom = lin.inputs.split(lin.cycle.u)
    return {**at_apex, **at_touchdown, **at_bottom}


def cycle_start_force(
    hopper: Hopper, lin: StepLinearization, K: Law, *, backend: str | None = None
) -> float | None:
    """The least vertical ground force (N) where the controlled cycle's own stance starts (after
    the impact and the changes within the hop), on a level ground: negative where the gait itself
    needs the ground to pull; None where its hop falls."""
    dyn = dynamics_class(backend)(hopper)
    law = feedback(hopper, lin, K, dyn)
    sim = simulate(
        dyn, lin.cycle.x, 1, rtol=RUN_RTOL, atol=RUN_ATOL, controller=_Once(law, 0, 0.0, {}),
        inputs=cycle_inputs(lin), contact="bilateral",
    )  # fmt: skip
    return sim.steps[0].start_grf_z if sim.steps else None


def _accounts(inputs: StepInputs, steps: list, used: np.ndarray) -> tuple[InputAccount, ...]:
    """Each input channel's account over ``steps`` (their ``work``), ``used`` the inputs' changes
    from the cycle's per hop; a parameter returned to the model's value at an apex without being an
    input there is a channel of its own (no RMS change)."""
    out = []
    extra = sorted({channel(w) for s in steps for w in s.work} - set(inputs.names))
    for i, name in enumerate((*inputs.names, *extra)):
        joules = [[w.joules for w in s.work if channel(w) == name] for s in steps]
        each = [j for hop in joules for j in hop]
        out.append(
            InputAccount(
                name,
                float(np.sqrt(np.mean(used[:, i] ** 2))) if len(used) and i < used.shape[1] else 0.0,
                float(sum(j for j in each if j > 0)),
                float(sum(j for j in each if j < 0)),
                np.array([sum(hop) for hop in joules], dtype=float),
            )
        )
    return tuple(out)


def channel(work) -> str:
    """The input channel's name of a :class:`hybrid.Work`: the parameter, with ``@touchdown`` or
    ``@bottom`` where it is set within the step (``control.inputs``' names)."""
    return work.parameter + {"apex": "", "touchdown": AT_TOUCHDOWN, "bottom": AT_BOTTOM}[work.timing]


class _Once:
    """``law`` for one simulated step numbered ``k`` (keeps the history in step order), measuring
    the apex as the state plus ``seen`` (the ground's offset where there is no preview, noise);
    at the apex the parameters in ``back`` not set there return to those values (the model's, as
    the controlled cycle has them at each apex)."""

    def __init__(self, law: StepFeedback, k: int, seen: np.ndarray | float, back: dict[str, float]) -> None:
        self.law, self.k, self.seen, self.back = law, k, seen, back
        self.at_bottom = None if law.at_bottom is None else (lambda _, y: law.at_bottom(k, y))

    def __call__(self, _: int, apex: np.ndarray) -> dict[str, float]:
        return {**self.back, **self.law(self.k, np.asarray(apex, dtype=float) + self.seen)}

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
             backend: str | None = None, conditions: LoopConditions = LoopConditions()) -> bool:  # fmt: skip
    """The hopper keeps hopping over ``ground`` and ends within ``tol`` of the cycle (every
    section coordinate, in its own unit; the apex height measured from the last ground)."""
    run = run_closed_loop(hopper, lin, K, ground, backend=backend, conditions=conditions)
    return run.fall is None and bool(np.abs(run.apexes[-1] - lin.cycle.x).max() < tol)


def largest_step(hopper: Hopper, lin: StepLinearization, K: Law, up: bool = False, hops: int = 150,
                 high: float = 0.25, resolution: float = 1e-3, *, backend: str | None = None,
                 conditions: LoopConditions = LoopConditions()) -> float:  # fmt: skip
    """The largest single step down (or up) of the ground, at the 10th touchdown, from which the
    hopper recovers (``recovers``: still hopping after ``hops`` hops, within 1e-2 of the cycle);
    bisection to ``resolution`` m, 0 if not even that, ``high`` if that too."""
    sign = -1.0 if up else 1.0

    def ok(h: float) -> bool:
        return recovers(
            hopper, lin, K, ground_profile(hops, step_down=sign * h), backend=backend, conditions=conditions
        )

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
    spec, lin, K, dx, hops, backend, conditions = args
    run = run_closed_loop(
        spec.load(), lin, K, np.zeros(hops), start=lin.cycle.x + dx, backend=backend, conditions=conditions
    )
    return run.fall is None and bool(np.abs(run.apexes[-1] - lin.cycle.x).max() < 1e-2)


def basin(hopper: Hopper, lin: StepLinearization, K: Law, dz: float = 0.02, dxdot: float = 0.2,
          points: int = 5, hops: int = 150, executor=None, *, backend: str | None = None,
          conditions: LoopConditions = LoopConditions()) -> float:  # fmt: skip
    """The fraction of a ``points x points`` grid of apex perturbations (height +-``dz`` m,
    forward speed +-``dxdot`` m/s) from which the closed loop returns within 1e-2 of the cycle in
    ``hops`` hops; on ``executor`` (any concurrent.futures Executor) when given."""
    layout = hopper.layout
    tasks = []
    for a in np.linspace(-dz, dz, points):
        for b in np.linspace(-dxdot, dxdot, points):
            dx = np.zeros(layout.section_size)
            dx[layout.index("z")], dx[layout.index("xdot")] = a, b
            tasks.append((hopper.spec, lin, K, dx, hops, backend, conditions))
    results = list(executor.map(_basin_point, tasks)) if executor else [_basin_point(t) for t in tasks]
    return float(np.mean(results))
