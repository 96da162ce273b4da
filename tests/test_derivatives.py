"""The check harness of the exact derivatives (issue "Exact monodromy"): every piece against
central differences over a log sweep of steps, which must show the V of truncation against
rounding error with its minimum below 1e-7 relative; the variational monodromy against
Richardson-extrapolated differences; its convergence in the tolerance; the energy multiplier of a
conservative cycle."""

from pathlib import Path

import numpy as np
import pytest

import hopper_pin as hp
from hopper_pin.dynamics.derivatives import Derivatives
from hopper_pin.dynamics.terms import PinocchioDynamics
from hopper_pin.gaits.analysis import eigen_analysis, energy_gradient
from hopper_pin.hybrid.phases import hopper_system
from hopper_pin.hybrid.resets import ImpactReset
from hopper_pin.hybrid.variational import variational_monodromy
from hopper_pin.maps.poincare import monodromy
from hopper_pin.settings import Tolerances

EXAMPLES = Path(__file__).resolve().parent.parent / "robots" / "examples"
MODELS = ["chls", "chcs", "utls", "utcs", "utes"]
ROBOTS = MODELS + [
    str(EXAMPLES / f"{n}.urdf") for n in ("chls_rewritten", "chls_foot_mass", "hip_ahead", "segmented_leg")
]
STEPS = 10.0 ** -np.arange(2.0, 10.0)


def _sweep(f, exact: np.ndarray, y: np.ndarray, columns=None) -> np.ndarray:
    """Relative error of central differences of ``f`` at ``y`` against ``exact``, per step."""
    columns = range(len(y)) if columns is None else columns
    scale = np.abs(exact).max()
    errors = []
    for h in STEPS:
        approx = np.empty_like(exact)
        for j in columns:
            e = np.zeros(len(y))
            e[j] = h * max(1.0, abs(y[j]))
            approx[..., j] = (f(y + e) - f(y - e)) / (2 * e[j])
        errors.append(np.abs((approx - exact)[..., list(columns)]).max() / scale)
    return np.array(errors)


def _assert_v(errors: np.ndarray, what: str) -> None:
    """The V: the error falls from the largest step (truncation) to a minimum below 1e-7 and rises
    again at the smallest (rounding). A piece that is quadratic in the state (CHLS's flight with
    its linear springs) has no truncation error: then the largest step is already exact."""
    k = int(np.argmin(errors))
    assert errors[k] < 1e-7, (what, errors)
    assert errors[-1] > 10 * errors[k], (what, errors)
    assert errors[0] > 10 * errors[k] or errors[0] < 1e-13, (what, errors)


def _state(hopper, rng, stance=True):
    n = hopper.model.nv
    q = hopper.rest_configuration + rng.uniform(-0.3, 0.3, n)
    q[1] = hopper.standing_height
    v = rng.normal(size=n)
    if not stance:
        q[list(hopper.layout.held)] = hopper.layout.rest
        v[list(hopper.layout.held)] = 0.0
    return np.concatenate((q, v))


@pytest.mark.parametrize("robot", ROBOTS, ids=lambda r: Path(r).stem)
def test_each_piece_against_central_differences(robot, rng):
    hopper = hp.load(robot)
    dyn = PinocchioDynamics(hopper)
    der = Derivatives(dyn)
    system = hopper_system(dyn, 0.01)
    flows = system.flows
    y = _state(hopper, rng)
    _assert_v(_sweep(lambda z: flows.stance_flow(0, z), der.stance_jacobian(y), y), "stance flow")
    _assert_v(_sweep(lambda z: flows.stance(z)[1], der.stance(y)[3], y), "ground force")
    _assert_v(
        _sweep(lambda z: np.array([flows.stance(z)[1][1]]), der.liftoff_gradient(y)[None], y), "liftoff guard"
    )
    _assert_v(_sweep(ImpactReset(dyn), der.impact_jacobian(y), y), "impact")
    td = np.array([system.touchdown.value(y)])
    assert td.shape == (1,)
    _assert_v(
        _sweep(lambda z: np.array([system.touchdown.value(z)]), der.touchdown_gradient(y)[None], y),
        "touchdown guard",
    )
    yf = _state(hopper, rng, stance=False)
    _assert_v(_sweep(lambda z: flows.flight_flow(0, z), der.flight_jacobian(yf), yf), "flight flow")


@pytest.fixture(scope="module")
def fixed_points():
    out = {}
    for name in MODELS:
        hopper = hp.load(name, overrides={"foot.radius": 0.05})
        out[name] = (hopper, hp.find_gait(hopper, 5.0, analysis="fixed_point").x)
    return out


@pytest.mark.parametrize("name", MODELS)
def test_whole_map_against_central_differences(fixed_points, name):
    """DP by the variational equations against central differences of the map at rtol 1e-12."""
    hopper, x = fixed_points[name]
    dyn = PinocchioDynamics(hopper)
    exact = variational_monodromy(dyn, x).matrix
    errors = [
        np.abs(monodromy(dyn, x, eps, 1e-12, 1e-14, method="fd").matrix - exact).max() / np.abs(exact).max()
        for eps in (1e-3, 1e-5, 1e-9)
    ]
    assert errors[1] < 1e-7 and errors[0] > errors[1] and errors[2] > errors[1], errors


def _leading(matrix: np.ndarray, k: int = 2) -> np.ndarray:
    values = np.linalg.eigvals(matrix)
    return values[np.argsort(-np.abs(values))][:k]


@pytest.mark.parametrize("name", MODELS)
def test_multipliers_against_richardson_and_in_the_tolerance(fixed_points, name):
    hopper, x = fixed_points[name]
    dyn = PinocchioDynamics(hopper)
    exact = _leading(variational_monodromy(dyn, x, 1e-12, 1e-14).matrix)
    tighter = _leading(variational_monodromy(dyn, x, 1e-13, 1e-15).matrix)
    coarse, fine = (monodromy(dyn, x, eps, 1e-12, 1e-14, method="fd").matrix for eps in (2e-5, 1e-5))
    richardson = _leading((4 * fine - coarse) / 3)
    assert np.abs((exact - richardson) / richardson).max() < 1e-8
    assert np.abs((exact - tighter) / tighter).max() < 1e-10


def test_a_conservative_cycle_has_its_energy_multiplier_at_one():
    """CHLS with the energy-neutral hip stiffness (docs/explanation/return_map.md, "Free parameters")."""
    hopper = hp.load("chls", overrides={"hip.stiffness": 8.845622})
    x = hp.find_gait(hopper, 5.0, analysis="fixed_point", tolerances=Tolerances(1e-12, 1e-13)).x
    dyn = PinocchioDynamics(hopper)
    dp = variational_monodromy(dyn, x).matrix
    eig = eigen_analysis(dp, dp, energy_gradient(dyn, x))
    assert abs(eig.values[eig.energy_index] - 1.0) < 1e-9


def test_newton_with_the_exact_jacobian_converges_quadratically():
    result = hp.find_gait(
        hp.load("utcs"), 5.0, guess=np.array([0.91, 0.0, 0.0, 5.0, -0.5, 7.0]), analysis="fixed_point"
    )
    r = np.array(result.residuals)
    assert result.success and r[-1] < 1e-10
    pairs = [(a, b) for a, b in zip(r[:-1], r[1:]) if a < 1e-2 and b > 1e-11]  # above the noise floor
    assert pairs and all(b < 50 * a * a for a, b in pairs), r


def test_variational_needs_the_pinocchio_backend():
    from hopper_pin.dynamics.closed_form_reference import ClosedFormDynamics

    with pytest.raises(hp.InputError, match="needs the Pinocchio backend"):
        hp.ApexMap(hp.load("chls"), backend=ClosedFormDynamics, method="variational")


PARAMETERS = (
    "leg.stiffness",
    "hip.stiffness",
    "trunk.mass",
    "d",
    "foot.radius",
    "leg.rest",
    "hip.rest",
    "gravity",
)


@pytest.mark.parametrize("name", ["chls", "utcs"])
def test_parameter_sensitivities_against_central_differences(fixed_points, name):
    """dP/dp from the variational integration against differences of the map at rtol 1e-12."""
    hopper, x = fixed_points[name]
    exact = hp.ApexMap(hopper, method="variational").jacobian(x, wrt=PARAMETERS + ("speed",))
    assert exact.method == "variational" and exact.parameter_jacobian.shape == (6, 9)
    np.testing.assert_array_equal(exact.parameter_jacobian[:, -1], exact.matrix[:, 3])  # speed is xdot
    tight = hp.ApexMap(hopper, fd_rtol=1e-12, fd_atol=1e-14, method="fd")
    for eps_errors in zip(*(
        [np.abs(col - ref).max() / np.abs(ref).max() for col, ref in zip(
            tight.jacobian(x, wrt=PARAMETERS, eps=eps).parameter_jacobian.T, exact.parameter_jacobian.T)]
        for eps in (1e-3, 1e-5, 1e-9)
    )):  # fmt: skip
        assert eps_errors[1] < 1e-6 and eps_errors[0] > eps_errors[1] and eps_errors[2] > eps_errors[1], (
            eps_errors
        )


def _flow_for(phase, der, size, until, y0, t0, with_jacobian):
    """Integrate a phase from (t0, y0) until its transition or time ``until`` (with Y = dy/dy0)."""
    from scipy.integrate import solve_ivp

    jac = der.flight_jacobian if phase.mode == "flight" else der.stance_jacobian

    def rhs(t, z):
        y = np.ascontiguousarray(z[:size])
        out = [phase.flow(t, y)]
        if with_jacobian:
            out.append((jac(y) @ z[size:].reshape(size, size)).ravel())
        return np.concatenate(out)

    guard = phase.transition.guard

    def event(t, z):
        return guard.value(np.ascontiguousarray(z[:size]))

    event.terminal, event.direction = True, guard.direction
    z0 = np.concatenate((y0, np.eye(size).ravel())) if with_jacobian else y0
    sol = solve_ivp(rhs, (t0, until), z0, method="DOP853", rtol=1e-13, atol=1e-15, events=[event])
    z = sol.y_events[0][0] if sol.t_events[0].size else sol.y[:, -1]
    t = float(sol.t_events[0][0]) if sol.t_events[0].size else until
    return t, z[:size], (z[size:].reshape(size, size) if with_jacobian else None)


@pytest.mark.parametrize("name", ["chls", "utes"])
@pytest.mark.parametrize("event", ["touchdown", "liftoff"])
def test_saltation_matrix_through_an_event(fixed_points, name, event):
    """The map from a state 2 ms before an event to the time 2 ms after it: its Jacobian is
    Phi_after S Phi_before; central differences of the map over a sweep of steps show the V."""
    from hopper_pin.dynamics.derivatives import saltation

    hopper, x = fixed_points[name]
    dyn = PinocchioDynamics(hopper)
    der = Derivatives(dyn)
    system = hopper_system(dyn, 0.2 * hopper.rest_leg_length)
    size = 2 * hopper.model.nv
    before, after = system.step[:2] if event == "touchdown" else system.step[1:]
    start = hopper.layout.full(x)
    t_event, _, _ = _flow_for(system.step[0], der, size, 5.0, start, 0.0, False)
    t0, y0 = 0.0, start
    if event == "liftoff":
        y_td = _flow_for(system.step[0], der, size, 5.0, start, 0.0, False)[1]
        t0, y0 = t_event, system.step[0].transition.reset(y_td)
        t_event = _flow_for(before, der, size, t0 + 5.0, y0, t0, False)[0]
    t_a, y_a, _ = _flow_for(before, der, size, t_event - 2e-3, y0, t0, False)
    t_b = t_event + 2e-3

    def through(y, jacobian=False):
        t_e, y_minus, phi1 = _flow_for(before, der, size, t_b, y, t_a, jacobian)
        y_plus = before.transition.reset(y_minus)
        _, y_end, phi2 = _flow_for(after, der, size, t_b, y_plus, t_e, jacobian)
        if not jacobian:
            return y_end
        DR = (
            der.impact_jacobian(y_minus)
            if event == "touchdown"
            else before.transition.reset.jacobian(y_minus)
        )
        grad = der.touchdown_gradient(y_minus) if event == "touchdown" else der.liftoff_gradient(y_minus)
        S = saltation(DR, before.flow(t_e, y_minus), after.flow(t_e, y_plus), grad)
        return phi2 @ S @ phi1

    exact = through(y_a, jacobian=True)
    errors = _sweep(through, exact, y_a)
    k = int(np.argmin(errors))
    assert errors[k] < 1e-7 and errors[-1] > 10 * errors[k], errors
