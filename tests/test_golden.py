"""What ``find-gait``, ``continue``, ``atlas`` and ``stabilize`` write for the paper's five models
is what the code wrote before it was moved into subpackages (``tests/golden.py``,
``tests/data/golden/``), up to timings, versions and the robot file's folder."""

from __future__ import annotations

import contextlib
import io
import json
import math

import pytest
from golden import GOLDEN, cases, run

pytestmark = pytest.mark.golden

REL = 1e-9
"""Numbers agree to this, relative (absolute below 1): the files were written on the compiled
core, where the same machine reproduces them to the bit; another CPU's BLAS kernels round
differently in the eigenvalue and linear solves (seen before at 1e-10 on the multipliers)."""


def _number(value):
    if isinstance(value, bool):
        return None
    if isinstance(value, (int, float)):
        return float(value)
    if isinstance(value, str):
        try:
            return float(value)
        except ValueError:
            return None
    return None


def _differences(a, b, path="") -> list[str]:
    """Where ``a`` and ``b`` differ: structure and strings exactly, numbers to :data:`REL`."""
    if isinstance(a, dict) and isinstance(b, dict):
        if a.keys() != b.keys():
            return [f"{path}: keys {sorted(a.keys() ^ b.keys())} differ"]
        return [d for k in a for d in _differences(a[k], b[k], f"{path}/{k}")]
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return [f"{path}: {len(a)} items, expected {len(b)}"]
        return [d for i, (x, y) in enumerate(zip(a, b)) for d in _differences(x, y, f"{path}[{i}]")]
    x, y = _number(a), _number(b)
    if x is not None and y is not None and not (isinstance(a, str) ^ isinstance(b, str)):
        if (math.isnan(x) and math.isnan(y)) or math.isclose(x, y, rel_tol=REL, abs_tol=REL):
            return []
        return [f"{path}: {a!r}, expected {b!r}"]
    return [] if a == b else [f"{path}: {a!r}, expected {b!r}"]


@pytest.mark.parametrize("name", sorted(cases()))
def test_output_as_before_the_move(name, tmp_path):
    expected = json.loads((GOLDEN / f"{name}.json").read_text())
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        code, data = run(name, tmp_path)
    assert code == expected["exit"]
    problems = _differences(data, expected["output"])
    assert not problems, f"{len(problems)} difference(s), the first: " + "; ".join(problems[:5])
