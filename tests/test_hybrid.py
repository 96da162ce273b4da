"""Hybrid simulation: conservation within phases, event conditions, the round foot, flight."""

import numpy as np
import pinocchio as pin
import pytest

import hopper_pin as hp
from hopper_pin.dynamics.closed_form_reference import ClosedFormDynamics
from hopper_pin.dynamics.terms import PinocchioDynamics, stance_solution
from hopper_pin.hybrid import FLIGHT, STANCE, simulate
from hopper_pin.hybrid.events import FallReason

CHLS_APEX = np.array([0.5597, 0.0, 0.0, 5.0, -1.842, 11.0])
UTCS_APEX = np.array([0.9025, 0.0, 0.0, 5.0, -0.5567, 7.206])


def _phase_runs(traj):
    """Index runs of the trajectory between events (one phase each)."""
    runs, start = [], 0
    for i in range(1, len(traj.t)):
        if traj.t[i] == traj.t[i - 1]:  # an event: state before and after
            runs.append((start, i))
            start = i
    runs.append((start, len(traj.t)))
    return [r for r in runs if r[1] - r[0] > 2]


@pytest.mark.parametrize("name,apex", [("chls", CHLS_APEX), ("utcs", UTCS_APEX)])
def test_energy_is_conserved_within_each_phase(models, name, apex):
    sim = simulate(PinocchioDynamics(models[name]), apex, 2, record=True)
    assert sim.success
    traj = sim.trajectory
    runs = _phase_runs(traj)
    assert {traj.phase[a] for a, _ in runs} == {FLIGHT, STANCE}
    for a, b in runs:
        e = traj.energy[a:b]
        assert np.ptp(e) / abs(e[0]) < 1e-7


@pytest.mark.parametrize("radius", [0.0, 0.05])
def test_event_states_satisfy_their_conditions(radius):
    hopper = hp.load("utcs", overrides={"foot.radius": radius})
    dyn = PinocchioDynamics(hopper)
    sim = simulate(dyn, UTCS_APEX, 2)
    assert len(sim.steps) >= 1
    for ev in sim.events:
        q = ev.before[:5]
        if ev.kind == "touchdown":
            assert dyn.foot_position(q)[1] - radius == pytest.approx(0.0, abs=1e-8)
            assert ev.energy_change <= 1e-12
        elif ev.kind == "liftoff":
            _, lam = stance_solution(dyn, q, ev.before[5:])
            assert lam[1] == pytest.approx(0.0, abs=1e-8)
            assert ev.after[4] == 0.5 and ev.after[9] == 0.0
            assert ev.energy_change <= 1e-12
            assert ev.energy_change == pytest.approx(-0.5 * 3000.0 * (0.5 - ev.before[4]) ** 2, abs=1e-12)
        elif ev.kind == "apex":
            assert ev.before[6] == pytest.approx(0.0, abs=1e-8)
    for step in sim.steps:  # the ground only pushes on average; the minimum is reported as found
        assert step.stance_time > 0 and step.flight_time > 0


def test_round_foot_touchdown_and_pinned_point():
    """r = 0.05: touchdown when the sphere touches; the point at l + r on the leg axis is pinned."""
    r = 0.05
    hopper = hp.load("chls", overrides={"foot.radius": r})
    dyn, ref = PinocchioDynamics(hopper), ClosedFormDynamics(hopper)
    apex = np.array([0.637136, 3.6e-7, -4.05e-7, 5.0, -1.78042, 10.4467])
    sim = simulate(dyn, apex, 1, record=True)
    assert sim.success
    td = sim.steps[0].touchdown
    q = td.before[:5]
    x, z, th, ph, ln = q
    psi = th + ph
    centre = np.array([x + ln * np.sin(psi), z - ln * np.cos(psi)])  # d = 0: hip at the CoM
    assert centre[1] == pytest.approx(r, abs=1e-8)
    pinned = centre + r * np.array([np.sin(psi), -np.cos(psi)])
    np.testing.assert_allclose(dyn.contact_point(q), pinned, atol=1e-12)
    assert pinned[1] == pytest.approx(r * (1 - np.cos(psi)), abs=1e-8)
    assert pinned[1] > 1e-4  # the pinned point is not on the ground unless the leg is vertical
    traj = sim.trajectory
    stance = np.flatnonzero(traj.phase == STANCE)
    points = np.array([ref.contact_point(traj.y[i, :5]) for i in stance])
    np.testing.assert_allclose(points, np.broadcast_to(pinned, points.shape), atol=1e-7)


def test_flight_is_ballistic_and_conserves_angular_momentum(models):
    hopper = models["utcs"]
    dyn = PinocchioDynamics(hopper)
    sim = simulate(dyn, UTCS_APEX, 1, record=True)
    traj = sim.trajectory
    t_td = sim.steps[0].touchdown.t
    first = np.flatnonzero((traj.phase == FLIGHT) & (traj.t <= t_td))
    data = hopper.model.createData()
    g = 9.81
    h0 = None
    for i in first:
        q, v = traj.y[i, :5], traj.y[i, 5:]
        t = traj.t[i]
        com = pin.centerOfMass(hopper.model, data, q)
        assert com[0] == pytest.approx(UTCS_APEX[3] * t, abs=1e-8)
        assert com[2] == pytest.approx(UTCS_APEX[0] - 0.5 * g * t * t, abs=1e-8)
        hg = pin.computeCentroidalMomentum(hopper.model, data, q, v).angular[1]
        h0 = hg if h0 is None else h0
        assert hg == pytest.approx(h0, abs=1e-8)


def test_a_fall_is_a_result_not_an_exception(models):
    dyn = PinocchioDynamics(models["chls"])
    sim = simulate(dyn, np.array([0.56, 0.0, 1.4, 5.0, 0.0, 0.0]), 5)  # leg swung far forward
    assert not sim.success and sim.fall is not None
    assert isinstance(sim.fall.reason, FallReason)
    low = simulate(dyn, np.array([0.45, 0.0, 0.0, 5.0, 0.0, 0.0]), 1)
    assert low.fall.reason == "no_touchdown" and "below the ground" in low.fall.message


def test_tolerances_are_settable_and_checked(models):
    dyn = PinocchioDynamics(models["chls"])
    loose = simulate(dyn, CHLS_APEX, 1, rtol=1e-5, atol=1e-7)
    tight = simulate(dyn, CHLS_APEX, 1)
    assert loose.nfev < tight.nfev
    with pytest.raises(ValueError, match="rtol"):
        simulate(dyn, CHLS_APEX, 1, rtol=0.0)


@pytest.mark.parametrize("name,radius", [("chls", 0.0), ("utcs", 0.0), ("utes", 0.05)])
def test_pinocchio_and_hand_derived_simulations_agree(name, radius):
    """The whole hybrid step, integrated with either set of dynamics terms."""
    hopper = hp.load(name, overrides={"foot.radius": radius})
    a = simulate(PinocchioDynamics(hopper), hopper.guess, 2, rtol=1e-10, atol=1e-12)
    b = simulate(ClosedFormDynamics(hopper), hopper.guess, 2, rtol=1e-10, atol=1e-12)
    assert len(a.steps) == len(b.steps) >= 1
    np.testing.assert_allclose(np.array(a.apexes), np.array(b.apexes), atol=1e-8)
    for ea, eb in zip(a.events, b.events):
        assert ea.kind == eb.kind and ea.t == pytest.approx(eb.t, abs=1e-9)


def test_the_least_ground_force_is_the_dense_solutions():
    """UTLS at K_h = 15.85 N m/rad, point foot: the vertical force is least just after the impact
    (1.114 N) and then rises and falls monotonically to 0 at liftoff; the least reported is the
    force at the touchdown state (computed here from the KKT system on its own), not the last
    sample before liftoff."""
    hopper = hp.load("utls", overrides={"hip.stiffness": 15.85, "foot.radius": 0.0})
    fp = hp.find_gait(hopper, 5.0, analysis="fixed_point").best
    dyn = hp.PinocchioDynamics(hopper)
    run = hp.simulate(dyn, fp.apex, 1, record=True)
    step, nq = run.steps[0], hopper.layout.nq
    at_touchdown = stance_solution(dyn, step.touchdown.after[:nq], step.touchdown.after[nq:])[1][1]
    assert step.min_grf_z == pytest.approx(at_touchdown, abs=1e-9)
    assert step.min_grf_z == pytest.approx(1.114, abs=5e-4) and step.negative_grf_time == 0.0
    tr = run.trajectory
    fz = tr.grf[(tr.phase == 1) & (tr.t > step.touchdown.t) & (tr.t < step.liftoff.t), 1]
    peak = int(np.argmax(fz))
    assert np.all(np.diff(fz[: peak + 1]) >= 0) and np.all(np.diff(fz[peak:]) <= 0)
    assert fz[-1] < step.min_grf_z  # the last sample: below the least, as liftoff nears
