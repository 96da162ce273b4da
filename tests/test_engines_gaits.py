"""The engine contract (``engine_cases.py``) on gaits and derivatives of the return map: each
engine on the compiled core gives the Python path's fixed points, multipliers (the exact ``DP``
of the variational equations), losses and open-loop falls, its parameter Jacobians, and its
finite-difference ``DP`` in one batch."""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest
from engine_cases import CASES, CORES, REFERENCE, REGRESSION, apex_of, paper

import hopper_pin as hp


@cache
def gait(engine: str, case: str) -> hp.FixedPoint:
    return hp.find_gait(paper(case), 5.0, guess=np.array(REGRESSION[case]["start"]), backend=engine).best


@pytest.mark.parametrize("case", CASES)
@pytest.mark.parametrize("engine", CORES)
def test_fixed_points_and_multipliers_agree(engine, case):
    """find_gait: the fixed point, every multiplier (exact DP), losses, period, stance time and
    the open-loop fall agree to 1e-10."""
    a, b = gait(REFERENCE, case), gait(engine, case)
    np.testing.assert_allclose(b.apex, a.apex, rtol=0, atol=1e-10)
    scale = np.abs(a.eigen.values).max()
    np.testing.assert_allclose(b.eigen.values, a.eigen.values, rtol=0, atol=1e-10 * scale)
    for key in ("impact_loss", "liftoff_loss", "energy_change", "period", "stance_time", "min_grf_z"):
        assert getattr(b.measures, key) == pytest.approx(getattr(a.measures, key), abs=1e-10), key
    assert (b.steps_survived, b.fall_reason) == (a.steps_survived, a.fall_reason)


WRT = ("hip.stiffness", "foot.radius", "speed")


@cache
def sensitivities(engine: str) -> hp.Monodromy:
    """DP and dP/dp (WRT) of UTCS's point-foot cycle from the variational equations."""
    apex_map = hp.ApexMap(paper("utcs_r0"), backend=hp.engine.backend(engine), method="variational")
    return apex_map.jacobian(apex_of("utcs_r0"), wrt=WRT)


@pytest.mark.parametrize("engine", CORES)
def test_parameter_sensitivities_agree(engine):
    """DP (to 1e-10) and dP/dp in the hip stiffness, foot radius (at its bound 0) and speed (to
    1e-8 per column), from the core's variational equations (the generated engine's on its
    generated Jacobians; foot.radius changes the model, so its perturbed models get code of their
    own) against the Python ones (same difference formulas for the explicit partials, one-sided
    at the radius's bound 0), in one evaluation."""
    a, b = sensitivities(REFERENCE), sensitivities(engine)
    np.testing.assert_allclose(b.matrix, a.matrix, rtol=0, atol=1e-10 * np.abs(a.matrix).max())
    for k in range(len(WRT)):
        col = a.parameter_jacobian[:, k]
        np.testing.assert_allclose(b.parameter_jacobian[:, k], col, rtol=0, atol=1e-8 * np.abs(col).max())
    assert b.evaluations == 1


@pytest.mark.parametrize("engine", CORES)
def test_batched_finite_differences_equal_the_column_by_column_ones(engine):
    """The core's FD monodromy (one batch of 12 maps, or 24 with the check) is the same matrix as
    map by map, and the Python path's batch (a loop of maps) gives the same maps."""
    hopper, backend = paper("utcs_r0.05"), hp.engine.backend(engine)
    x = apex_of("utcs_r0.05")
    fast = hp.ApexMap(hopper, backend=backend, threads=2, method="fd").jacobian(x, check=True)
    assert fast.evaluations == 24
    one = hp.ApexMap(hopper, backend=backend, method="fd")
    eps = one.eps
    cols = []
    for j in range(len(x)):
        e = np.zeros(len(x))
        e[j] = eps
        plus = one(x + e, rtol=one.fd_rtol, atol=one.fd_atol).apex
        minus = one(x - e, rtol=one.fd_rtol, atol=one.fd_atol).apex
        cols.append((plus - minus) / (2 * eps))
    np.testing.assert_array_equal(fast.matrix, np.column_stack(cols))
    X = x + np.outer([0.0, 1e-3, -1e-3], np.ones(len(x)))
    py = hp.ApexMap(hopper, backend=hp.engine.backend(REFERENCE)).batch(X)
    np.testing.assert_allclose(hp.ApexMap(hopper, backend=backend).batch(X), py, rtol=0, atol=1e-10)
