"""The compiled core (``hopper_pin/engine/_core``, C++ on Pinocchio's C++ API) as an engine
(:class:`hopper_pin.hybrid.Engine`).

:class:`CompiledDynamics` is :class:`~hopper_pin.dynamics.terms.PinocchioDynamics` with the core
beside it, which walks the hybrid system's own table (``hybrid/phases.py``, handed over as codes
by :meth:`CoreCodes.table`): ``hybrid.simulate`` hands it every simulation without a controller
(recorded ones too: the trajectory comes back with scipy's own dense-output objects around the
core's coefficients) and gets back a :class:`~hopper_pin.hybrid.simulation.Simulation` of the
same events, steps and falls; a run with a controller goes through ``hybrid.run_steps`` on a
:class:`CoreStepper`; ``variational.variational_monodromy`` gets the exact ``DP`` and ``dP/dp``.
The C++ integrator follows scipy's DOP853 step for step, so the engines agree to round-off
(``tests/test_engines*.py``). The Python path stays the reference, and the fallback wherever the
extension does not import.

The model crosses to C++ as Pinocchio's own serialization of the model the Python loader built
and checked (``Model.saveToString``), so the two paths cannot disagree about the robot; the
extension must be built against the same ``pin`` version as the one installed (it is checked at
import).

Backends by name: ``"python"`` (:class:`PinocchioDynamics`), ``"compiled"``
(:class:`CompiledDynamics`), ``"generated"`` (:class:`GeneratedDynamics`: the compiled core with
its right-hand sides and the variational equations' flow Jacobians from code that CasADi
generates from Pinocchio's algorithms, ``codegen.py``; needs the ``casadi`` extra), ``"auto"``
(compiled where it imports, else Python), the default. The backend is always passed (the
commands' ``--backend``, the tasks sent to worker processes); nothing reads it from the
environment.
"""

from __future__ import annotations

import hashlib
import importlib
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, replace
from functools import cached_property
from pathlib import Path

import numpy as np
import pinocchio as pin

import hopper_pin.engine.codegen as codegen
from hopper_pin.dynamics.terms import PinocchioDynamics
from hopper_pin.engine.dense import dense_piece
from hopper_pin.errors import InputError
from hopper_pin.hybrid.engine import Part
from hopper_pin.hybrid.events import Event, EventKind, Fall, FallReason
from hopper_pin.hybrid.phases import HybridSystem, hopper_system
from hopper_pin.hybrid.recording import FLIGHT, STANCE, Recorder
from hopper_pin.hybrid.simulation import MAX_PHASE_EVALUATIONS, MAX_PHASE_TIME, Simulation, Step
from hopper_pin.hybrid.table_walk import apex_fall, phase_fall
from hopper_pin.hybrid.variational import VariationalResult
from hopper_pin.settings import BACKENDS

BATCH_CHUNK = 64
"""Rows of a batch per call of the core (``CoreEngine.apex_batch``)."""
SOURCES = (
    "core.cpp",
    "body.cpp",
    "body.hpp",
    "dop853.hpp",
    "dop853_tables.hpp",
    "small_lu.hpp",
    "springs.hpp",
)
"""The core's sources, in the order of CMakeLists.txt's fingerprint."""


@dataclass(frozen=True)
class CoreCodes:
    """The codes the core exports for its inputs and results: the spring laws it knows (a model
    with another law runs on Python), its event kinds, how a phase or a step ended (named as
    :func:`hopper_pin.hybrid.phase_fall` names them, and ``not_finite_apex`` and
    ``foot_below_apex`` for a step that cannot start), and the guards, modes, resets and
    destinations (``section``, ``fall``) of the phase table it walks."""

    laws: Mapping[str, int]
    events: Mapping[int, EventKind]
    ends: Mapping[int, str]
    guards: Mapping[str, int]
    modes: Mapping[str, int]
    resets: Mapping[str, int]
    next: Mapping[str, int]

    @classmethod
    def of(cls, module) -> CoreCodes:
        return cls(
            dict(module.LAW_CODES),
            {int(code): EventKind(name) for name, code in module.EVENT_CODES.items()},
            {int(code): name for name, code in module.END_CODES.items()},
            dict(module.GUARD_CODES),
            dict(module.MODE_CODES),
            dict(module.RESET_CODES),
            dict(module.NEXT_CODES),
        )

    def event(self, kind: EventKind) -> int:
        """The core's code of the event ``kind``."""
        return next(code for code, k in self.events.items() if k is kind)

    def table(self, system: HybridSystem) -> tuple[list, ...] | None:
        """``system``'s phases as the core's ``set_phases`` takes them (modes, and each exit's
        guard, event, reset and next phase), or None where the core lacks a guard or reset."""
        rows: tuple[list, ...] = ([], [], [], [], [])
        for phase in system.phases:
            exits = phase.exits
            if any(e.guard.name not in self.guards for e in exits):
                return None
            if any(e.reset is not None and e.reset.name not in self.resets for e in exits):
                return None
            rows[0].append(self.modes[str(phase.mode)])
            rows[1].append([self.guards[e.guard.name] for e in exits])
            rows[2].append([-1 if e.event is None else self.event(e.event) for e in exits])
            rows[3].append([self.resets["none" if e.reset is None else e.reset.name] for e in exits])
            rows[4].append([
                system.index(e.to) if e.to is not None else self.next["section" if e.ends_step else "fall"]
                for e in exits
            ])  # fmt: skip
        return rows


def _import_core():
    """The extension module, or the reason it is not usable (a string)."""
    try:
        _core = importlib.import_module("hopper_pin.engine._core")
    except ImportError as err:
        return f"the compiled core is not installed ({err})"

    if _core.PINOCCHIO_VERSION != pin.__version__:
        return (
            f"the compiled core was built against Pinocchio {_core.PINOCCHIO_VERSION} but {pin.__version__} "
            "is installed; reinstall hopper-pin"
        )
    source = _source_sha256()
    if source is not None and source != getattr(_core, "SOURCE_SHA256", None):
        return "the compiled core was built from other sources than these; rebuild it with pip install -e ."
    return _core


def _source_sha256() -> str | None:
    """The fingerprint CMake gives the core's sources, from the sources beside this module (an
    editable install); None where they are not there (a wheel ships only the built core)."""
    folder = Path(__file__).resolve().parent / "_core"
    try:
        parts = [hashlib.sha256((folder / name).read_bytes()).hexdigest() for name in SOURCES]
    except OSError:
        return None
    return hashlib.sha256("".join(parts).encode()).hexdigest()


def core_module():
    """The compiled core's extension module; InputError naming why where it cannot run."""
    core = _import_core()
    if isinstance(core, str):
        raise InputError(f"backend compiled: {core}; use --backend python")
    return core


def unavailable() -> str | None:
    """None when the compiled core imports and matches the installed Pinocchio, else why not."""
    core = _import_core()
    return core if isinstance(core, str) else None


def backend_name(name: str | None = None) -> str:
    """The backend ``name`` resolves to (``"python"``, ``"compiled"`` or ``"generated"``): ``None``
    and ``"auto"`` are compiled where the core imports, else python. InputError for an unknown
    name, or for ``"compiled"`` or ``"generated"`` where it cannot run (naming why)."""
    if name is None:
        name = "auto"
    if name not in BACKENDS:
        raise InputError(f"backend: expected one of {', '.join(BACKENDS)}, got {name!r}")
    why = unavailable()
    if name in ("compiled", "generated") and why is not None:
        raise InputError(f"backend {name}: {why}; use --backend python")
    if name == "generated":
        why = codegen.unavailable()
        if why is not None:
            raise InputError(f"backend generated: {why}; or use --backend compiled")
    if name == "auto":
        return "python" if why is not None else "compiled"
    return name


def backend(name: str | None = None) -> type[PinocchioDynamics]:
    """The dynamics class of the backend ``name`` (see :func:`backend_name`)."""
    return {"compiled": CompiledDynamics, "generated": GeneratedDynamics}.get(
        backend_name(name), PinocchioDynamics
    )


class CompiledDynamics(PinocchioDynamics):
    """Pinocchio dynamics with the compiled hybrid step beside it (built on first use)."""

    @cached_property
    def core(self):
        """The C++ model, or None where the core cannot run this model (then Python runs it)."""
        return self._make_core()

    @cached_property
    def serialized(self) -> tuple[str, str]:
        """``Model.saveToString()`` of the model and of its flight model ("" for none): what
        crosses to C++ (the core, the generated tier's generator)."""
        flight = self.flight_model
        return self.hopper.model.saveToString(), "" if flight is None else flight.saveToString()

    @cached_property
    def _module(self):
        """The extension module, or why it is not usable (``_import_core``), once per object."""
        return _import_core()

    @cached_property
    def codes(self) -> CoreCodes | None:
        """The core's codes (None where the core does not import)."""
        return None if isinstance(self._module, str) else CoreCodes.of(self._module)

    def _make_core(self):
        return None if isinstance(self._module, str) else _build(self._module, self, self.codes)

    @cached_property
    def engine(self) -> CoreEngine | None:
        """The compiled core as this model's engine (``hybrid.Engine``); None where the core
        cannot run this model (then the Python path runs it)."""
        return None if self.core is None else CoreEngine(self)


class CoreEngine:
    """The compiled core as an engine (:class:`hopper_pin.hybrid.Engine`) of one model: the same
    phase table, events, resets and falls as the Python path, in C++."""

    def __init__(self, dyn: CompiledDynamics) -> None:
        self.dyn = dyn

    def simulate(self, apex: np.ndarray, steps: int, **options) -> Simulation:
        """``hybrid.simulate`` without a controller on the core, all steps in one call."""
        return _simulate(self.dyn, self.dyn.core, apex, steps, **options)

    def stepper(self, **limits) -> CoreStepper:
        """The core as the controller loop's stepper (``hybrid.run_steps``)."""
        return CoreStepper(self.dyn, self.dyn.core, _StepCores(self.dyn, self.dyn.core), limits)

    def variational(self, apex: np.ndarray, rtol: float, atol: float, *, max_phase_time: float, leg_min: float,
                    steps: int, parameters) -> VariationalResult | None:  # fmt: skip
        """``hybrid.variational_monodromy`` on the core: the same equations, saltation matrices
        and difference formulas for the parameter columns (None when a model involved has no
        core)."""
        engines = [[d.engine for d in p.models] for p in parameters]
        if any(e is None for group in engines for e in group):
            return None
        cores = [[e.dyn.core for e in group] for group in engines]
        return _variational(self.dyn, apex, rtol, atol, max_phase_time, leg_min, steps, parameters, cores)

    def apex_batch(
        self, X: np.ndarray, steps: int, rtol: float, atol: float, leg_min: float, threads: int
    ) -> np.ndarray:
        """The map at every row of ``X`` in one call on ``threads`` threads without the GIL, in
        chunks of :data:`BATCH_CHUNK` rows (so that Ctrl-C is seen between them)."""
        core = self.dyn.core
        return np.vstack([
            core.apex_batch(part, steps, rtol, atol, MAX_PHASE_TIME, MAX_PHASE_EVALUATIONS, leg_min, threads)[0]
            for part in np.array_split(X, max(1, len(X) // BATCH_CHUNK))
        ])  # fmt: skip


class GeneratedDynamics(CompiledDynamics):
    """The compiled core with the generated tier attached (``codegen.attach``: built on first
    use, cached, checked against the direct calls). Where it cannot be built or fails its check,
    the core runs on its direct calls, with a warning that says why."""

    def _make_core(self):
        core = super()._make_core()
        if core is not None:
            try:
                codegen.attach(core, *self.serialized, self.hopper.foot.contact_frame)
            except codegen.GenerationError as err:
                warnings.warn(f"{err}; the compiled core runs on direct Pinocchio calls", stacklevel=2)
        return core

    @property
    def generated(self) -> bool:
        """Whether the core runs on generated code."""
        core = self.core
        return core is not None and core.has_generated


def _build(module, dyn: CompiledDynamics, codes: CoreCodes):
    """The core of ``dyn``'s model and its flight model (the held joints locked)."""
    hopper = dyn.hopper
    if any(s.law.name not in codes.laws for s in hopper.springs):
        return None
    layout = hopper.layout
    table = codes.table(hopper_system(dyn, 0.0))
    if table is None:
        return None
    core = module.Core(
        *dyn.serialized,
        hopper.foot.contact_frame,
        hopper.foot.centre_frame,
        hopper.hip_joint,
        float(hopper.foot.radius),
        [s.index for s in hopper.springs],
        [codes.laws[s.law.name] for s in hopper.springs],
        [float(s.stiffness) for s in hopper.springs],
        [float(s.rest) for s in hopper.springs],
        list(layout.held),
        [float(r) for r in layout.rest],
        list(layout.section_index),
    )
    core.set_phases(*table)
    return core


def _simulate(
    dyn: CompiledDynamics,
    core,
    apex,
    steps,
    *,
    rtol,
    atol,
    max_phase_time,
    leg_min,
    x0,
    max_calls,
    record=False,
):

    apex = dyn.layout.check_section(apex)
    r = core.simulate(apex, steps, rtol, atol, max_phase_time, max_calls, leg_min, x0, record)
    apexes = list(r.apexes.copy())
    events = _events(r, dyn.codes)
    done = [
        Step.of(start, events[3 * k : 3 * k + 3], apexes[k], apexes[k + 1].copy(), float(leg))
        for k, (start, leg) in enumerate(zip(r.step_start, r.min_leg))
    ]
    fall = None if r.fall_kind < 0 else _fall(dyn, r, leg_min, max_phase_time, max_calls)
    trajectory = None
    if record:
        rec = _recorded(core, r, events)
        for k, step in enumerate(done):
            low, negative = rec.stance_stats(step.touchdown.t, step.liftoff.t)
            done[k] = replace(step, min_grf_z=low, negative_grf_time=negative)
        trajectory = rec.finish()
    return Simulation(apexes, done, events, fall, trajectory, int(r.nfev), steps)


def _events(r, codes: CoreCodes) -> list[Event]:
    """The core's events in today's type. The core's arrays are views of its result, so each is
    copied once; an event's states are rows of those copies."""
    before, after, impulse = r.event_before.copy(), r.event_after.copy(), r.impulse.copy()
    events = []
    for i, (code, t, (e0, e1)) in enumerate(
        zip(r.event_kind.tolist(), r.event_t.tolist(), r.event_energy.tolist())
    ):
        kind = codes.events[code]
        if kind in (EventKind.APEX, EventKind.BOTTOM):  # no reset
            y = before[i]
            events.append(Event(kind, t, y, y, e0, e1))
        else:
            touchdown = kind is EventKind.TOUCHDOWN
            events.append(Event(kind, t, before[i], after[i], e0, e1, impulse[i] if touchdown else None))
    return events


class _StepCores:
    """The core for a controller's parameter values: spring rests (the held joints' too) changed
    on a copy of the base core, in microseconds (``Hopper.rest_changes`` checks them); any other
    parameter through ``Hopper.with_parameters`` and a core of its own (milliseconds)."""

    def __init__(self, dyn: CompiledDynamics, core) -> None:
        self.hopper, self.core = dyn.hopper, core
        self.spring = {s.joint: (j, s.index) for j, s in enumerate(dyn.hopper.springs)}
        self.held = {i: j for j, i in enumerate(dyn.hopper.layout.held)}
        self.data = dyn.hopper.model.createData()

    def __call__(self, values: dict[str, float]):
        rests = self.hopper.rest_changes(values, self.data)
        if rests is None:
            core = CompiledDynamics(self.hopper.with_parameters(values)).core
            if core is None:
                raise InputError(f"{values}: the compiled core cannot run this model; use --backend python")
            return core
        spring, held = list(self.core.spring_rest), list(self.core.held_rest)
        for joint, x in rests.items():
            j, i = self.spring[joint]
            spring[j] = x
            if i in self.held:
                held[self.held[i]] = x
        return self.core.with_rest(spring, held)


class CoreStepper:
    """The compiled core as the controller loop's stepper (:class:`hopper_pin.hybrid.Stepper`): one
    core call a part, on the core of the parameter values in force (``_StepCores``)."""

    def __init__(
        self, dyn: CompiledDynamics, core, cores: _StepCores, limits: Mapping[str, float],
        phases: Mapping[str, int] | None = None,
    ) -> None:  # fmt: skip
        self.dyn, self.core, self.cores, self.limits = dyn, core, cores, limits
        if phases is None:
            phases = {p.name: i for i, p in enumerate(hopper_system(dyn, limits["leg_min"]).phases)}
        self.phases = phases
        """The table's phase positions by name (the same table for every parameter value)."""

    def run(self, start: str | None, t: float, y: np.ndarray, stop: EventKind | None) -> Part:
        lim, codes = self.limits, self.dyn.codes
        r = self.core.simulate(
            self.dyn.layout.section(y), 1, lim["rtol"], lim["atol"], lim["max_phase_time"], lim["max_calls"],
            lim["leg_min"], float(y[0]), False, -1 if start is None else self.phases[start],
            -1 if stop is None else codes.event(stop), y, t,
        )  # fmt: skip
        fall = (
            None
            if r.fall_kind < 0
            else _fall(self.dyn, r, lim["leg_min"], lim["max_phase_time"], lim["max_calls"])
        )
        return Part(
            tuple(_events(r, codes)), float(r.end_t), np.array(r.end_y), float(r.part_min_leg), fall, int(r.nfev),
            len(r.apexes) > 1,
        )  # fmt: skip

    def energy(self, y: np.ndarray) -> float:
        return float(self.core.energy(y))

    def reset_held(self, y: np.ndarray) -> np.ndarray:
        return np.array(self.core.reset_held(y))

    def with_inputs(self, values: Mapping[str, float]) -> CoreStepper:
        return CoreStepper(self.dyn, self.cores(dict(values)), self.cores, self.limits, self.phases)

    def normal_force(self, y: np.ndarray) -> float:
        return float(
            self.core.sample_terms(np.asarray(y, dtype=float)[None, :], np.ones(1, dtype=np.int32))[0][0, 1]
        )

    def stance_stats(self, t0: float, t1: float) -> tuple[None, None]:
        return None, None

    def trajectory(self) -> None:
        return None


def _recorded(core, r, events):
    """The Python path's recorder fed with the core's solver points and dense outputs (scipy's
    own ``Dop853DenseOutput`` and ``OdeSolution`` around them, so that ``Trajectory.sample``
    interpolates exactly as on the Python path), with the ground force and energy of the
    samples from the core."""

    rec = Recorder(None, terms=core.sample_terms)
    for i, (phase, ts, t_old, t_new, y_old, F) in enumerate(
        zip(r.seg_phase, r.seg_ts, r.seg_t_old, r.seg_t, r.seg_y_old, r.seg_F)
    ):
        rec.add(phase, dense_piece(ts, t_old, t_new, y_old, F))
        if i < len(events):
            event = events[i]
            rec.jump(event.t, event.after, STANCE if event.kind is EventKind.TOUCHDOWN else FLIGHT)
    return rec


def _variational(dyn, apex, rtol, atol, max_phase_time, leg_min, steps, parameters, cores):

    apex = dyn.layout.check_section(apex)
    r = dyn.core.variational(
        apex, steps, rtol, atol, max_phase_time, MAX_PHASE_EVALUATIONS, leg_min, cores,
        [list(p.weights) for p in parameters], [float(p.h) for p in parameters],
    )  # fmt: skip
    if r.fall_kind >= 0:
        phase = hopper_system(dyn, leg_min).phases[r.fall_phase]
        reason = {
            "exit": phase.exits[r.fall_exit].fall if r.fall_exit >= 0 else None,
            "timeout": phase.timeout,
            "failed": FallReason.INTEGRATION_FAILED,
            "work_limit": FallReason.WORK_LIMIT,
            "not_finite": FallReason.NOT_FINITE,
        }[dyn.codes.ends[r.fall_kind]]
        message = f"{reason} in the variational {phase.name}"
        fall = Fall(reason, float(r.fall_t), phase.mode, message, np.array(r.fall_y))
        return VariationalResult(None, None, fall, int(r.nfev))
    return VariationalResult(
        np.array(r.matrix), np.array(r.apex), None, int(r.nfev), np.array(r.parameter_jacobian)
    )


def _fall(dyn, r, leg_min: float, max_phase_time: float, max_calls: int) -> Fall:
    """The core's fall codes as the Python path words them (``hybrid.phase_fall``)."""

    t, y = float(r.fall_t), np.array(r.fall_y)
    codes = dyn.codes
    kind = codes.ends[r.fall_kind]
    if kind == "not_finite_apex":
        return apex_fall(FallReason.NOT_FINITE, t, y)
    if kind == "foot_below_apex":
        return apex_fall(FallReason.NO_TOUCHDOWN, t, y)
    phase = hopper_system(dyn, leg_min).phases[r.fall_phase]
    return phase_fall(phase, kind, t, y, exit=r.fall_exit, max_phase_time=max_phase_time,
                      max_phase_evaluations=max_calls)  # fmt: skip
