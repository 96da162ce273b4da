"""The paper's five models must never move: fixed points, multipliers, losses and survival are
compared with the values of main before the general model (tests/data/regression_paper.json).

The fixed points and the losses are held to 1e-9 (they reproduce to about 1e-12 on another
CPU). The finite-difference multipliers are held to ``FD_MULTIPLIERS`` of the largest: the
differences divide the map's round-off by their step, so they move with the CPU's BLAS kernels
(they agreed to 1e-9 of the largest on the Intel Xeon machines of earlier sessions; on an AMD
EPYC without AVX-512 they come out up to 5.8e-8 of the largest apart, from the same code)."""

import json
from pathlib import Path

import numpy as np
import pytest

import hopper_pin as hp

DATA = json.loads((Path(__file__).parent / "data" / "regression_paper.json").read_text())["cases"]
CASES = [k for k, v in DATA.items() if v is not None]
FD_MULTIPLIERS = 1e-7
"""The central differences' accuracy on the monodromy matrix, relative to its largest multiplier
(about 8 digits, docs/explanation/return_map.md, "Finite differences")."""


@pytest.mark.parametrize("case", CASES)
def test_paper_model_numbers_do_not_move(case):
    ref = DATA[case]
    name, radius = case.split("_r")
    hopper = hp.load(name, overrides={"foot.radius": float(radius)})
    result = hp.find_gait(hopper, 5.0, guess=np.array(ref["start"]), monodromy="fd", backend="python")
    assert result.success, result.message
    fp = result.best
    np.testing.assert_allclose(fp.apex, ref["apex"], rtol=0, atol=1e-9)
    values = np.array([complex(re, im) for re, im in ref["eigenvalues"]])
    scale = np.abs(values).max()
    np.testing.assert_allclose(fp.eigen.values, values, rtol=0, atol=FD_MULTIPLIERS * scale)
    assert fp.eigen.energy_index == ref["energy_index"]
    m = fp.measures
    for key in ("impact_loss", "liftoff_loss", "energy_change", "period", "stance_time", "min_grf_z"):
        assert getattr(m, key) == pytest.approx(ref[key], rel=1e-9, abs=1e-9), key
    assert fp.steps_survived == ref["steps_survived"]
    assert fp.fall_reason == ref["fall_reason"]


@pytest.mark.parametrize("case", CASES)
def test_exact_multipliers_agree_with_the_stored_ones(case):
    """The variational DP (the default) against the stored central differences: within the
    differences' own accuracy (the leading two about 1e-8 relative, the small ones 1e-6)."""
    ref = DATA[case]
    name, radius = case.split("_r")
    hopper = hp.load(name, overrides={"foot.radius": float(radius)})
    fp = hp.find_gait(hopper, 5.0, guess=np.array(ref["start"]), analysis="stability").best
    np.testing.assert_allclose(fp.apex, ref["apex"], rtol=0, atol=1e-9)
    values = np.array([complex(re, im) for re, im in ref["eigenvalues"]])
    np.testing.assert_allclose(fp.eigen.values[:2], values[:2], rtol=5e-8, atol=0)
    np.testing.assert_allclose(fp.eigen.values, values, rtol=0, atol=2e-6)
