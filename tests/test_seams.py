"""The seams: guards, resets and section; the controller hook; ReturnMap and Monodromy; Newton's
statuses; the executor; every fall reason from a constructed case."""

from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pinocchio as pin
import pytest

import hopper_pin as hp
from hopper_pin.dynamics.terms import PinocchioDynamics
from hopper_pin.gaits.analysis import eigen_analysis
from hopper_pin.gaits.newton_method import Backtracking, iterate, least_squares_step
from hopper_pin.gaits.solver import GaitProblem, NewtonStatus, newton
from hopper_pin.gaits.starts import ScanGrid, scan
from hopper_pin.hybrid.events import FallReason
from hopper_pin.hybrid.phases import hopper_system
from hopper_pin.hybrid.resets import ImpactReset
from hopper_pin.maps.poincare import ApexMap, monodromy, return_map

CHLS_FIXED_POINT = np.array([0.5597, 0.0, 0.0, 5.0, -1.842, 11.0])


@pytest.fixture(scope="module")
def chls():
    hopper = hp.load("chls")
    return hopper, hp.find_gait(hopper, 5.0, analysis="stability").best


# ---------------------------------------------------------------- guards, resets, section


def test_touchdown_guard_gradient_is_the_foot_jacobian(models, rng):
    """The guard's gradient (central differences) against Pinocchio's frame Jacobian of the foot."""
    hopper = models["utcs"]
    dyn = PinocchioDynamics(hopper)
    touchdown = hopper_system(dyn, 0.1).touchdown
    data = hopper.model.createData()
    for _ in range(5):
        y = np.concatenate((rng.uniform(-0.5, 0.5, 5) + [0, 1, 0, 0, 0.45], rng.normal(size=5)))
        pin.computeJointJacobians(hopper.model, data, y[:5])
        pin.updateFramePlacements(hopper.model, data)
        jac = pin.getFrameJacobian(
            hopper.model, data, hopper.foot.centre_frame, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        )
        expected = np.concatenate((jac[2], np.zeros(5)))
        np.testing.assert_allclose(touchdown.gradient(y), expected, atol=1e-7)


def test_impact_reset_jacobian_and_momentum(models, rng):
    hopper = models["chls"]
    dyn = PinocchioDynamics(hopper)
    reset = ImpactReset(dyn)
    y = np.array([0.0, 0.45, 0.05, 0.6, 0.5, 5.0, -2.0, -1.5, 9.0, 0.0])
    y_plus, impulse = reset.apply(y)
    q = y[:5]
    M, J = dyn.mass_matrix(q), dyn.contact_jacobian(q)
    np.testing.assert_allclose(J @ y_plus[5:], 0.0, atol=1e-10)  # the contact point stops
    np.testing.assert_allclose(M @ (y_plus[5:] - y[5:]), J.T @ impulse, atol=1e-10)
    # the Jacobian's v block is exact, its q block central differences: check both against a
    # finite difference of the whole map in random directions
    jac = reset.jacobian(y)
    for _ in range(3):
        d = rng.normal(size=10) * 1e-6
        np.testing.assert_allclose(reset(y + d) - reset(y - d), 2 * jac @ d, atol=1e-11)


def test_section_embed_and_project(models):
    layout = models["utes"].layout
    apex = hopper_system(PinocchioDynamics(models["utes"]), 0.1).phase("ascent").transition.guard
    x = np.arange(1.0, 7.0)
    y = layout.full(x, x=2.5)
    np.testing.assert_array_equal(layout.section(y), x)
    assert y[0] == 2.5 and y[layout.zdot] == 0.0 and y[4] == 0.5  # x0, zdot = 0, the leg at rest
    np.testing.assert_array_equal(layout.section_embedding.T @ layout.section_embedding, np.eye(6))
    np.testing.assert_array_equal(layout.section_embedding @ x + [2.5, 0, 0, 0, 0.5, 0, 0, 0, 0, 0], y)
    assert apex.name == "apex" and apex.gradient(y)[layout.zdot] == 1.0 and apex.gradient(y).sum() == 1.0


# ---------------------------------------------------------------- every fall reason


class _Singular(PinocchioDynamics):
    """A flight force ``-1/(z - 0.55)^2`` pulls the trunk into a singularity in finite time."""

    def flight_qdd(self, q, v, tau):
        qdd = super().flight_qdd(q, v, tau)
        qdd[1] -= 1.0 / (q[1] - 0.55) ** 2
        return qdd


@pytest.mark.parametrize(
    "model,apex,options,reason,phase",
    [
        ("utcs", [0.5, np.pi, 0, 5, 0, 0], {}, "trunk_on_ground", "flight"),  # upside down
        ("utcs", [1.0, 1.2, 1.5, 2, 0, 0], {}, "hip_on_ground", "flight"),  # leg pointing up
        ("chls", [3.0, 0, 0, 0, 0, 0], {}, "leg_collapsed", "stance"),  # a 2.5 m drop
        ("chls", [0.45, 0, 0, 5, 0, 0], {}, "no_touchdown", "flight"),  # foot below the ground
        ("chls", [0.6, 0, 0, 5, 0, 0], {"max_phase_time": 0.01}, "no_touchdown", "flight"),
        ("chls", [0.51, 0, 0, 1, 0, 0], {"max_phase_time": 0.05}, "no_liftoff", "stance"),
        ("chls", [0.56, 0, 1.4, 5, 0, 0], {}, "no_apex", "flight"),  # leg swung far forward
        ("chls", [0.5001, 0, 0, 5, 0, 0], {"max_phase_time": 0.03}, "no_apex", "flight"),
        ("chls", [np.nan, 0, 0, 5, 0, 0], {}, "not_finite", "flight"),
        ("singular", [0.6, 0, 0, 5, 0, 0], {}, "integration_failed", "flight"),
        ("chls", [0.6, 0, 0, 5, 0, 0], {"max_phase_evaluations": 50}, "work_limit", "flight"),
        ("chls", [0.6, 0, 0, 5, 0, 0], {"max_phase_seconds": 0.0}, "work_limit", "flight"),
        # the paper's UTLS cycle pulls just after touchdown (f_z -4.02 N)
        ("utls", [0.7969, 0, 0, 5, -1.175, 10.36], {"contact": "unilateral"}, "ground_pulls", "stance"),
    ],
)
def test_each_fall_reason_is_reached(model, apex, options, reason, phase):
    dyn = _Singular(hp.load("chls")) if model == "singular" else PinocchioDynamics(hp.load(model))
    sim = hp.simulate(dyn, np.array(apex, dtype=float), 3, **options)
    assert not sim.success and sim.fall.reason is FallReason(reason), sim.message
    assert sim.fall.phase == phase and sim.fall.message in sim.message
    if reason not in ("not_finite", "integration_failed", "work_limit"):
        assert np.all(np.isfinite(sim.fall.state))


def test_every_fall_reason_has_a_case():
    cases = test_each_fall_reason_is_reached.pytestmark[0].args[1]
    assert {c[3] for c in cases} == {r.value for r in FallReason}


# ---------------------------------------------------------------- the controller hook


def test_constant_controller_equals_the_open_loop_model():
    base = PinocchioDynamics(hp.load("chls"))
    changed = PinocchioDynamics(hp.load("chls", overrides={"hip.stiffness": 10.2, "leg.rest": 0.502}))
    calls = []

    def controller(k, apex):
        calls.append((k, apex.copy()))
        return {"hip.stiffness": 10.2, "leg.rest": 0.502}

    start = CHLS_FIXED_POINT.copy()
    start[0] += 0.002  # the longer leg needs a higher apex
    closed = hp.simulate(base, start, 4, controller=controller)
    opened = hp.simulate(changed, start, 4)
    assert len(closed.steps) == len(opened.steps) >= 2
    np.testing.assert_array_equal(np.array(closed.apexes), np.array(opened.apexes))
    assert closed.fall.reason == opened.fall.reason and closed.fall.t == opened.fall.t
    assert [k for k, _ in calls] == list(range(len(closed.steps) + 1))  # once per apex that starts a step
    np.testing.assert_array_equal(calls[1][1], closed.apexes[1])
    assert closed.steps[0].inputs == {"hip.stiffness": 10.2, "leg.rest": 0.502}
    assert closed.steps[1].liftoff.after[4] == 0.502  # the held leg resets to the new rest length


def test_controller_input_holds_until_changed():
    base = PinocchioDynamics(hp.load("chls"))
    sim = hp.simulate(base, CHLS_FIXED_POINT, 3, controller=lambda k, a: {"hip.rest": 0.02} if k == 1 else {})
    first = hp.simulate(base, CHLS_FIXED_POINT, 1)
    np.testing.assert_array_equal(sim.apexes[1], first.apexes[1])  # step 1 in open loop
    assert [s.inputs for s in sim.steps] == [{}, {"hip.rest": 0.02}, {"hip.rest": 0.02}]
    shifted = PinocchioDynamics(hp.load("chls", overrides={"hip.rest": 0.02}))
    # step 2 with the new rest angle, against a fresh start there (t = 0): integration accuracy
    np.testing.assert_allclose(sim.apexes[2], hp.simulate(shifted, sim.apexes[1], 1).apexes[1], atol=1e-7)


# ---------------------------------------------------------------- ReturnMap and Monodromy


def test_apex_map_is_a_return_map(chls):
    hopper, fp = chls
    m = ApexMap(hopper)
    assert isinstance(m, hp.ReturnMap)
    value = m(fp.apex)
    free = [0, 1, 2, 4, 5]  # xdot is fixed, not solved for: the cycle loses a little speed
    np.testing.assert_allclose(value.apex[free], fp.apex[free], atol=1e-9)
    assert value.fall is None
    assert m(np.array([0.45, 0, 0, 5, 0, 0])).fall.reason is FallReason.NO_TOUCHDOWN


def test_monodromy_result_and_parameter_columns(chls):
    hopper, fp = chls
    m = ApexMap(hopper, method="fd")
    mono = m.jacobian(fp.apex, wrt=("leg.stiffness", "hip.stiffness"), check=True)
    assert mono.success and mono.method == "fd"
    assert mono.matrix.shape == (6, 6) and mono.parameter_jacobian.shape == (6, 2)
    assert mono.evaluations == 2 * 2 * 8
    assert mono.steps[-2:] == pytest.approx((3000e-6, 10e-6))  # eps * max(1, |p|) per parameter
    np.testing.assert_allclose(
        mono.matrix, fp.monodromy.matrix, rtol=0, atol=1e-7 * np.abs(mono.matrix).max()
    )
    assert 0 < mono.error < 1e-3 * np.abs(mono.matrix).max()
    # the parameter column against a plain difference with a much larger step
    h = 1.0
    up = m(fp.apex, {"leg.stiffness": 3000.0 + h}, rtol=1e-10, atol=1e-12).apex
    down = m(fp.apex, {"leg.stiffness": 3000.0 - h}, rtol=1e-10, atol=1e-12).apex
    np.testing.assert_allclose(mono.parameter_jacobian[:, 0], (up - down) / (2 * h), rtol=1e-4, atol=1e-9)


def test_a_fall_inside_the_jacobian_is_a_status(chls):
    hopper, fp = chls
    # the foot is 6 cm above the ground at the apex: z - 6.5 cm puts it below
    mono = monodromy(hopper, fp.apex, eps=0.065, method="fd")
    assert not mono.success and mono.status == "falls" and mono.matrix is None
    assert mono.fall.reason is FallReason.NO_TOUCHDOWN
    assert mono.message.startswith("the point z +- 6.5e-02 falls (no_touchdown)")


def test_period_two_map_and_chain_rule(chls):
    hopper, fp = chls
    dyn = PinocchioDynamics(hopper)
    x = fp.apex + np.array([1e-4, 0, 0, 0, 1e-3, 0])
    once = return_map(dyn, x).apex
    # the same two steps, integrated once on and once from a fresh start (x = 0, t = 0)
    np.testing.assert_allclose(return_map(dyn, x, steps=2).apex, return_map(dyn, once).apex, atol=1e-7)
    d2 = monodromy(dyn, fp.apex, steps=2).matrix
    d1 = fp.monodromy.matrix
    np.testing.assert_allclose(d2, d1 @ d1, rtol=0, atol=1e-4 * np.abs(d2).max())


def test_newton_returns_the_jacobian_it_used(chls):
    hopper, fp = chls
    problem = GaitProblem(hopper, (("xdot", 5.0),))
    start = fp.apex + np.array([1e-4, 1e-5, 0, 0, 1e-3, 1e-3])
    res = newton(problem, problem.unknowns(start))
    assert res.success and res.status is NewtonStatus.CONVERGED and res.nit >= 1
    free = [i for i in range(6) if i != 3]
    expected = fp.monodromy.matrix[np.ix_(free, free)] - np.eye(5)
    np.testing.assert_allclose(res.jacobian, expected, atol=1e-4 * np.abs(expected).max())


# ---------------------------------------------------------------- Newton's statuses


class _Toy:
    """A one-unknown problem with a closed-form residual (Newton's logic without a hopper)."""

    def __init__(self, f):
        self.f = f

    def residual(self, u, fd=False):
        return self.f(u)

    def steps_for(self, u, eps):
        return np.full(len(u), eps)

    def jacobian(self, u, eps):
        return np.array([[(self.f(u + eps)[0] - self.f(u - eps)[0]) / (2 * eps)]]), 2


def test_newton_statuses(models):
    sq = newton(_Toy(lambda u: np.array([u[0] ** 2 - 2.0])), np.array([1.0]))
    assert sq.status is NewtonStatus.CONVERGED and sq.u[0] == pytest.approx(np.sqrt(2), abs=1e-10)
    flat = newton(_Toy(lambda u: np.array([1.0])), np.array([0.3]))
    assert flat.status is NewtonStatus.SINGULAR and not flat.success
    no_root = newton(_Toy(lambda u: np.array([u[0] ** 2 + 1.0])), np.array([1e-3]), max_halvings=12)
    assert no_root.status is NewtonStatus.LINE_SEARCH and "lowered the residual" in no_root.message
    problem = GaitProblem(models["chls"], (("xdot", 5.0),))
    falls = newton(problem, problem.unknowns(np.array([0.45, 0, 0, 5.0, 0, 0])))
    assert falls.status is NewtonStatus.FALLS and "initial guess falls" in falls.message
    slow = newton(problem, problem.unknowns(CHLS_FIXED_POINT), max_iter=1)
    assert slow.status is NewtonStatus.MAX_ITER and slow.nit == 1 and len(slow.residuals) == 2


def test_one_newton_full_steps_backtracking_and_least_squares():
    """The atlas's and the controlled cycle's variants: full steps end where an iterate falls
    (here beyond u = 5), where backtracking halves the step; least squares takes the same
    steps as the square solve."""

    def f(u):
        return None if u[0] > 5.0 else np.array([u[0] ** 2 - 2.0])

    def jac(u):
        return np.array([[2.0 * u[0]]]), 0

    full = iterate(f, jac, np.array([0.1]), tol=1e-12, max_iter=30)
    assert full.status is NewtonStatus.FALLS and "iterate falls" in full.message and full.nit == 0
    damped = iterate(f, jac, np.array([0.1]), tol=1e-12, max_iter=30, rule=Backtracking())
    assert damped.success and damped.u[0] == pytest.approx(np.sqrt(2), abs=1e-12) and damped.steps[0] < 1
    plain = iterate(f, jac, np.array([1.0]), tol=1e-12, max_iter=30)
    lsq = iterate(f, jac, np.array([1.0]), tol=1e-12, max_iter=30, solve=least_squares_step)
    assert plain.success and plain.steps == (1.0,) * plain.nit and lsq.nit == plain.nit
    np.testing.assert_allclose(lsq.u, plain.u, rtol=1e-15)
    assert plain.nfev == plain.nit + 1


# ---------------------------------------------------------------- stability verdict


def test_stability_verdict_skips_the_energy_eigenvalue():
    grad = np.array([1.0, 0.0, 0.0])
    stable = eigen_analysis(np.diag([1.0, 0.5, -0.9]), np.diag([1.0, 0.5, -0.9]), grad)
    assert stable.stable and stable.values[stable.energy_index] == 1.0
    unstable = eigen_analysis(np.diag([1.0, 1.2, 0.3]), np.diag([1.0, 1.2, 0.3]), grad)
    assert not unstable.stable and unstable.values[unstable.energy_index] == 1.0
    # a map that loses energy: the energy eigenvalue is below 1 but is still the one skipped
    lossy = eigen_analysis(np.diag([0.97, 0.2, -0.5]), np.diag([0.97, 0.2, -0.5]), grad)
    assert lossy.values[lossy.energy_index] == 0.97 and lossy.stable


def test_paper_models_are_unstable_and_utcs_needs_a_pulling_ground(chls):
    _, fp = chls
    assert not fp.eigen.stable  # Table III: -5.8 and 2.2 for CHLS
    utcs = hp.find_gait(hp.load("utcs"), 5.0)
    m = utcs.best.measures
    assert m.min_grf_z < 0 and m.negative_grf_time > 0
    assert hp.io.gait_result_to_json(utcs)["fixed_points"][0]["grf_negative"] is True
    from hopper_pin.viz.report import gait_table

    assert "NEGATIVE: the ground would have to pull" in gait_table(utcs)


# ---------------------------------------------------------------- executor, analysis levels


def test_scan_on_a_process_pool_equals_serial(models):
    problem = GaitProblem(models["chls"], (("xdot", 5.0),))
    grid = ScanGrid(clearance=(0.03, 0.1, 2), thetadot=(-2.0, -1.5, 2), phidot=(10.0, 11.0, 2))
    seen = []
    p1, n1 = scan(problem, grid, progress=lambda done, total: seen.append((done, total)))
    with ProcessPoolExecutor(2) as pool:
        p2, n2 = scan(problem, grid, executor=pool)
    np.testing.assert_array_equal(p1, p2)
    np.testing.assert_array_equal(n1, n2)
    assert seen[-1] == (8, 8) and np.all(p1[:, 3] == 5.0) and np.all(np.diff(n1[np.isfinite(n1)]) >= 0)


def test_scan_keeps_the_backend(models):
    """The workers build the problem's own backend (here one that always fails), not Pinocchio's."""
    grid = ScanGrid(clearance=(0.05, 0.05, 1), thetadot=(-1.8, -1.8, 1), phidot=(11.0, 11.0, 1))
    assert np.isfinite(scan(GaitProblem(models["chls"], (("xdot", 5.0),)), grid)[1][0])
    odd = GaitProblem(models["chls"], (("xdot", 5.0),), backend=_Singular)
    with ProcessPoolExecutor(1) as pool:
        assert scan(odd, grid, executor=pool)[1][0] == np.inf


def test_analysis_levels(chls):
    hopper, _ = chls
    fixed = hp.find_gait(hopper, 5.0, analysis="fixed_point").best
    assert fixed.monodromy is None and fixed.eigen is None and fixed.measures is None
    full = hp.find_gait(hopper, 5.0).best
    assert full.measures is not None and full.steps_survived == 9
    np.testing.assert_array_equal(fixed.apex, full.apex)
    with pytest.raises(hp.InputError, match="analysis"):
        hp.find_gait(hopper, 5.0, analysis="everything")
