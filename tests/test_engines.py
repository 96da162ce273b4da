"""One contract for every engine that runs the hybrid system: the Python path, the compiled core
on direct Pinocchio calls and the core on generated code (``engine_cases.py``). This file holds
the physics of a run and the terms an engine integrates; ``test_engines_simulate.py`` its runs,
falls and controlled runs against the Python path's, ``test_engines_gaits.py`` its fixed points,
monodromy and parameter Jacobians.

On each of the paper's five models (both feet; CHCS with its 5 cm foot only), two steps from the
model's stored guess must satisfy, on each engine:

- the event conditions: at touchdown the foot sphere touches the ground, at liftoff the vertical
  ground force is zero, at apex the vertical speed is zero;
- the impact: ``M (v+ - v-) = J^T Lambda`` with the reported impulse, ``J v+ = 0`` after it, and
  energy lost, not gained;
- energy: conserved by each flight and each stance (event to event), lost at liftoff by exactly
  the held leg's spring energy;
- the step's bookkeeping: the apex state is the section of the state at the apex event.

The core's terms (both engines on it) at random states equal the Python path's: right-hand
sides, ground force, impact and energy, and the derivatives the variational equations use.
"""

from __future__ import annotations

import numpy as np
import pytest
from engine_cases import CORES, ENGINES, ROBOTS, dynamics, random_states

import hopper_pin as hp
from hopper_pin.dynamics import Derivatives, PinocchioDynamics, energy, impact, stance_solution
from hopper_pin.hybrid import EventKind, PhaseDynamics, simulate

CASES = [
    (name, r)
    for name in ("chls", "chcs", "utls", "utcs", "utes")
    for r in (0.0, 0.05)
    if (name, r) != ("chcs", 0.0)
]
"""The paper's models with a point foot and with a 5 cm foot (CHCS has its cycle only with the
latter, and stores no start for the point foot)."""
EVENT = 1e-8
"""Event conditions hold to this (m, N or m/s): the guards are located on the dense output."""
ENERGY = 1e-7
"""Energy is conserved within a phase to this, relative, at the default tolerances."""


@pytest.fixture(scope="module", params=CASES, ids=[f"{n}_r{r}" for n, r in CASES])
def hopper(request) -> hp.Hopper:
    name, radius = request.param
    return hp.load(name, overrides={"foot.radius": radius})


@pytest.mark.parametrize("engine", ENGINES)
def test_every_engine_keeps_the_physics_contract(engine, hopper):
    dyn = dynamics(engine, hopper)
    reference = PinocchioDynamics(hopper)  # the terms the checks use, the same on every engine
    n = hopper.layout.nq
    sim = simulate(dyn, hopper.guess, 2)
    assert sim.success, sim.message
    radius, zdot = hopper.foot.radius, hopper.layout.names.index("zdot")
    for ev in sim.events:
        q, v = ev.before[:n], ev.before[n:]
        if ev.kind is EventKind.TOUCHDOWN:
            assert reference.foot_position(q)[1] - radius == pytest.approx(0.0, abs=EVENT)
            M, J = reference.mass_matrix(q), reference.contact_jacobian(q)
            v_plus, impulse = impact(M, J, v)
            np.testing.assert_allclose(ev.after[n:], v_plus, rtol=0, atol=1e-9)
            np.testing.assert_allclose(M @ (ev.after[n:] - v), J.T @ ev.impulse, rtol=0, atol=1e-9)
            np.testing.assert_allclose(ev.impulse, impulse, rtol=0, atol=1e-9)
            assert np.abs(J @ ev.after[n:]).max() < 1e-9
            assert ev.energy_change <= 1e-9
        elif ev.kind is EventKind.LIFTOFF:
            assert stance_solution(reference, q, v)[1][1] == pytest.approx(0.0, abs=EVENT)
            held = [s for s in hopper.springs if s.index in hopper.layout.held]
            stored = sum(s.energy(q[s.index]) - s.energy(ev.after[s.index]) for s in held)
            assert ev.energy_change == pytest.approx(-stored, abs=1e-9)
        elif ev.kind is EventKind.APEX:
            assert ev.before[zdot] == pytest.approx(0.0, abs=EVENT)
    for before, after in zip(sim.events, sim.events[1:]):  # a phase from one event to the next
        assert after.energy_before == pytest.approx(before.energy_after, rel=ENERGY)
    for k, step in enumerate(sim.steps):
        np.testing.assert_array_equal(sim.apexes[k + 1], step.apex_after)
        np.testing.assert_allclose(step.apex_after, hopper.layout.section(step.apex.after), rtol=0, atol=0)


@pytest.mark.parametrize("name,hopper", ROBOTS, ids=[n for n, _ in ROBOTS])
@pytest.mark.parametrize("engine", CORES)
def test_terms_equal_the_python_paths(engine, name, hopper, rng):
    """Flight and stance flows, ground force, impact and energy at random states: the same
    Pinocchio model on both sides (it crossed as its own serialization), so to round-off."""
    dyn, core = PinocchioDynamics(hopper), dynamics(engine, hopper).core
    flows, n = PhaseDynamics(dyn), hopper.layout.nq
    for y in random_states(hopper, rng, 10):
        scale = 1.0 + np.abs(flows.flight_flow(0.0, y)).max()
        np.testing.assert_allclose(core.flight_flow(y), flows.flight_flow(0.0, y), rtol=0, atol=1e-12 * scale)
        qdd, lam = stance_solution(dyn, y[:n], y[n:])
        qdd_c, lam_c = core.stance(y)
        np.testing.assert_allclose(qdd_c, qdd, rtol=0, atol=1e-11 * (1 + np.abs(qdd).max()))
        np.testing.assert_allclose(lam_c, lam, rtol=0, atol=1e-11 * (1 + np.abs(lam).max()))
        M, _, J, _ = dyn.stance_terms(y[:n], y[n:])
        v_plus, impulse = impact(M, J, y[n:])
        y_plus, impulse_c = core.impact(y)
        np.testing.assert_allclose(y_plus, np.concatenate((y[:n], v_plus)), rtol=0, atol=1e-12)
        np.testing.assert_allclose(impulse_c, impulse, rtol=0, atol=1e-12)
        e = energy(dyn, y[:n], y[n:]).total
        assert core.energy(y) == pytest.approx(e, rel=1e-13, abs=1e-12)


@pytest.mark.parametrize("name,hopper", ROBOTS, ids=[n for n, _ in ROBOTS])
@pytest.mark.parametrize("engine", CORES)
def test_derivatives_equal_the_python_ones(engine, name, hopper, rng):
    """Flow Jacobians (on the generated engine its generated ones, which its variational
    equations use), the impact's Jacobian and the guard gradients against derivatives.py (the
    same formulas; derivatives.py is itself checked against central differences)."""
    der, core = Derivatives(PinocchioDynamics(hopper)), dynamics(engine, hopper).core
    generated = core.has_generated
    for y in random_states(hopper, rng, 5):
        for got, want in [
            (core.flow_jacobian(0, y, generated=generated), der.flight_jacobian(y)),
            (core.flow_jacobian(1, y, generated=generated), der.stance_jacobian(y)),
            (core.impact_jacobian(y), der.impact_jacobian(y)),
            (core.guard_gradient(0, y), der.touchdown_gradient(y)),
            (core.guard_gradient(1, y), der.liftoff_gradient(y)),
        ]:
            np.testing.assert_allclose(got, want, rtol=0, atol=1e-11 * (1 + np.abs(want).max()))
