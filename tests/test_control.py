"""Step-to-step feedback: the textbook LQR gain on a linear map, the Hautus test, and the
closed-loop multipliers predicted from (A, B, K) against the simulated closed-loop map."""

import numpy as np
import pytest

import hopper_pin as hp
from hopper_pin.control import (
    StepFeedback,
    StepInputs,
    closed_loop_multipliers,
    controllability,
    dlqr,
    linearize,
)
from hopper_pin.dynamics.terms import PinocchioDynamics
from hopper_pin.maps.poincare import central_jacobian


def test_scalar_lqr_is_the_textbook_gain():
    a, b, q, r = 1.7, 0.6, 2.0, 0.5
    K, P = dlqr(np.array([[a]]), np.array([[b]]), np.array([[q]]), np.array([[r]]))
    p = P[0, 0]
    # the scalar Riccati equation b^2 p^2 + (r - a^2 r - q b^2) p - q r = 0, its positive root
    c2, c1, c0 = b * b, r - a * a * r - q * b * b, -q * r
    assert p == pytest.approx((-c1 + np.sqrt(c1 * c1 - 4 * c2 * c0)) / (2 * c2), rel=1e-12)
    assert K[0, 0] == pytest.approx(a * b * p / (r + b * b * p), rel=1e-12)


def test_lqr_gain_equals_the_riccati_iteration():
    A = np.array([[1.2, 0.3], [0.0, 0.9]])
    B = np.array([[0.0], [1.0]])
    Q, R = np.eye(2), np.array([[0.1]])
    P = Q.copy()
    for _ in range(2000):  # value iteration of the Riccati difference equation
        P = Q + A.T @ P @ A - A.T @ P @ B @ np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)
    K, P_are = dlqr(A, B, Q, R)
    np.testing.assert_allclose(P_are, P, rtol=1e-10)
    np.testing.assert_allclose(K, np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A), rtol=1e-10)


def test_hautus_test_names_the_unreachable_mode():
    A = np.diag([2.0, 0.5])
    assert controllability(A, np.array([[1.0], [1.0]])).message == "controllable"
    c = controllability(A, np.array([[1.0], [0.0]]))
    assert not c.controllable and c.stabilizable and "0.5" in c.message
    assert not controllability(A, np.array([[0.0], [1.0]])).stabilizable


@pytest.fixture(scope="module")
def utcs():
    hopper = hp.load("utcs")
    x = hp.find_gait(hopper, 5.0, analysis="fixed_point").x
    return hopper, x, linearize(hopper, x, ("hip.rest", "leg.rest"))


def test_rest_inputs_cannot_change_the_energy(utcs):
    """Held over a step, a rest angle or length does no work to first order: the energy mode
    (multiplier 0.9996) is the one mode the two inputs cannot move."""
    _, _, lin = utcs
    c = controllability(lin.A, lin.B)
    assert not c.controllable and c.stabilizable
    assert len(c.unreachable) == 1 and abs(c.unreachable[0] - 0.99958) < 1e-4


def test_closed_loop_multipliers_match_the_simulated_closed_loop_map(utcs):
    hopper, x, lin = utcs
    K, _ = dlqr(lin.A, lin.B, np.eye(6), 10.0 * np.eye(2))
    predicted = closed_loop_multipliers(lin.A, lin.B, K)
    assert np.abs(predicted).max() < 1  # stabilized, the energy mode left where it was
    law = StepFeedback(StepInputs.parse(hopper, lin.inputs), lin.x, lin.u, K)
    dyn = PinocchioDynamics(hopper)

    def closed(xk):
        sim = hp.simulate(dyn, xk, 1, rtol=1e-12, atol=1e-14, controller=law)
        return sim.apexes[-1] if sim.success else None

    # Richardson over the steps 1e-5 and 2e-5: the differences' eps^2 error (1e-6) cancels
    fine, coarse = (central_jacobian(closed, x, eps)[0] for eps in (1e-5, 2e-5))
    DP = (4 * fine - coarse) / 3
    np.testing.assert_allclose(DP, lin.A - lin.B @ K, rtol=0, atol=1e-7 * np.abs(DP).max())
    simulated = closed_loop_multipliers(DP, np.zeros((6, 1)), np.zeros((1, 6)))
    # the spectral radius to 1e-6; the small multipliers only to about 2.4e-6 (the matrices agree
    # to 1e-7 relative above, smaller steps only add integration noise)
    assert abs(simulated[0] - predicted[0]) < 1e-6
