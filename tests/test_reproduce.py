"""The paper's reproduction (scripts/reproduce_paper.py): CHLS with the 5 cm foot in CI, every
model and both feet with HOPPER_FULL=1."""

import importlib.util
import json
import os
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
FULL = bool(os.environ.get("HOPPER_FULL"))


def _script():
    if str(ROOT / "scripts") not in sys.path:
        sys.path.insert(0, str(ROOT / "scripts"))  # the scripts' shared provenance module
    spec = importlib.util.spec_from_file_location("reproduce_paper", ROOT / "scripts" / "reproduce_paper.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.slow
def test_reproduction_table(tmp_path):
    args = ["--out", str(tmp_path)] + ([] if FULL else ["--models", "chls", "--radii", "0.05"])
    assert _script().main(args) == 0
    table = (tmp_path / "reproduction.md").read_text()
    payload = json.loads((tmp_path / "reproduction.json").read_text())
    rows = payload["rows"]
    assert payload["provenance"]["script"] == "scripts/reproduce_paper.py" and payload["provenance"]["date"]
    assert "| chls paper |" in table
    chls = next(r for r in rows if r["model"] == "chls" and r["foot_radius"] == 0.05)
    assert chls["success"]
    lead = [round(re, 3) for re, _ in chls["eigenvalues"][:2]]
    assert lead == [-5.775, 2.243]
    sys.path.insert(0, str(ROOT / "docs"))
    import generate

    page = generate.reproduction(payload)  # the results page's generator takes a fresh run's JSON
    assert "-5.775, 2.243" in page and payload["provenance"]["machine"] in page
    if FULL:
        assert len(rows) == 10
        assert all(r["success"] for r in rows if r["foot_radius"] == 0.05)
