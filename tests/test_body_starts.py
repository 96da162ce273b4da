"""A body's search without a start: the scan of its section (its box, its points on the
section and on a held energy, its independence of the executor) and the gaits it finds, against
the examples' stored starts and the literature's walkers."""

from __future__ import annotations

import json
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest
import reference_walkers as ref

from hopper_pin.cli import main
from hopper_pin.gaits import find_body_gait, scan_body, search_body_gait, search_start
from hopper_pin.gaits.body_starts import scan_box, standing_height
from hopper_pin.hybrid.sections import Section, Symmetry
from hopper_pin.maps.stride_map import BodySection, StrideMap
from hopper_pin.model.body import load_body

EXAMPLES = Path(__file__).resolve().parent.parent / "robots" / "examples"
RUN = {"left.attack": 0.38397, "right.attack": 0.38397}
"""The slip biped's running attack (22 degrees) as its file's stored start names it."""


def without_start(name: str, tmp_path: Path) -> Path:
    """A copy of an example without its stored starts (``<hopper:guess>`` elements)."""
    text = (EXAMPLES / name).read_text()
    while "<hopper:guess" in text:
        a = text.index("<hopper:guess")
        text = text[:a] + text[text.index("/>", a) + 2 :]
    out = tmp_path / name
    out.write_text(text)
    return out


def section(body, text: str, mode=()) -> BodySection:
    return BodySection(body, Section.parse(text, body), frozenset(mode))


def test_standing_height_puts_the_lowest_foot_on_the_ground():
    compass = load_body(EXAMPLES / "compass_gait.urdf")
    assert standing_height(compass) == pytest.approx(1.0, abs=1e-12)
    slip = load_body(EXAMPLES / "slip_biped.urdf")
    attack = float(slip.value("left.attack"))
    assert standing_height(slip) == pytest.approx(np.cos(attack) * 1.0, abs=1e-12)


def test_the_scan_box_leaves_the_held_coordinates_out_and_scales_with_the_body():
    slip = load_body(EXAMPLES / "slip_biped.urdf", RUN)
    box = scan_box(section(slip, "apex"), {"z": 1.0})
    assert list(box) == ["xdot"]
    assert box["xdot"] == pytest.approx((0.0, 2 * np.sqrt(ref.G * standing_height(slip))))
    walk = scan_box(section(slip, "midstance:left", ["left"]), {"energy": 820.0})
    assert "xdot" not in walk and walk["z"][0] == walk["z"][1]


def test_the_scan_is_reproducible_on_the_section_and_the_same_on_an_executor():
    body = load_body(EXAMPLES / "slip_biped.urdf", RUN)
    layout = section(body, "apex")
    sym = Symmetry.parse("left=right", body)
    a = scan_body(layout, {"z": 1.0}, symmetry=sym, points=32)
    with ThreadPoolExecutor(2) as pool:
        b = scan_body(layout, {"z": 1.0}, symmetry=sym, points=32, executor=pool)
    np.testing.assert_array_equal(a.points, b.points)
    np.testing.assert_array_equal(a.residuals, b.residuals)
    assert np.all(a.points[:, layout.position("z")] == 1.0)
    assert np.all(np.diff(a.residuals[np.isfinite(a.residuals)]) >= 0)
    lo, hi = a.box["xdot"]
    assert np.all((lo <= a.points[:, 1]) & (a.points[:, 1] <= hi))


@pytest.mark.parametrize(
    "name, sec, mode, energy",
    [
        ("slip_biped.urdf", "midstance:left", ["left"], 820.0),
        ("compass_gait.urdf", "touchdown:right", ["right"], 150.0),
    ],
)
def test_a_held_energy_puts_every_scanned_state_on_that_energy_moving_forward(name, sec, mode, energy):
    # the compass gait's rates couple with its speed in the impact's projection: roots of both signs
    body = load_body(EXAMPLES / name)
    layout = section(body, sec, mode)
    found = scan_body(layout, {"energy": energy}, symmetry=Symmetry.parse("left=right", body), points=64)
    P = StrideMap(layout, backend="python")
    kept = found.points[np.all(np.isfinite(found.points), axis=1)]
    assert 0 < len(kept) < 64 or name == "slip_biped.urdf"
    for s in kept:
        assert P.dyn.energy(P.start(s)) == pytest.approx(energy, rel=1e-12)
        assert s[layout.position("xdot")] > 0


def test_a_scan_finds_the_slip_run_the_stored_start_finds(tmp_path, capsys):
    robot = without_start("slip_biped.urdf", tmp_path)
    body = load_body(robot, RUN)
    start = search_start(body, "apex", None, "left=right", {"z": 1.0}, required=False)
    assert start.guess is None and start.origin == "scan"
    gait = search_body_gait(body, start, points=64, monodromy=False)
    assert gait.success and gait.origin == "scan" and gait.scanned == 64
    assert [t["origin"] for t in gait.tried] == ["scan"] * len(gait.tried)
    stored = load_body(EXAMPLES / "slip_biped.urdf", RUN)
    s = search_start(stored, "apex", None, "left=right", {"z": 1.0})
    ref_gait = find_body_gait(
        stored, s.guess, section=s.section, fix=s.fix, symmetry=s.symmetry, monodromy=False
    )
    np.testing.assert_allclose(gait.x, ref_gait.x, atol=1e-8)
    # the command line: the scan, then the result file names where its start came from
    out = tmp_path / "run.json"
    args = ["find-gait", "--urdf", str(robot), "--set", "left.attack=0.38397", "--set", "right.attack=0.38397", "--symmetry", "left=right", "--fix", "z=1.0", "--scan-points", "64",
            "--workers", "1", "--quiet", "--analysis", "fixed_point", "--json", str(out)]  # fmt: skip
    assert main(args) == 0
    assert "start: a scan's state" in capsys.readouterr().out
    data = json.loads(out.read_text())
    assert data["origin"] == "scan" and data["scanned"] == 64 and data["tried"][-1]["status"] == "converged"


def test_scan_points_are_checked_refused_for_a_hopper_and_an_unreachable_energy_named(capsys):
    robot = str(EXAMPLES / "slip_biped.urdf")
    assert main(["find-gait", "--urdf", robot, "--scan-points", "0"]) == 2
    assert "--scan-points" in capsys.readouterr().err
    assert main(["find-gait", "--model", "chls", "--scan-points", "64"]) == 2
    assert "--scan-points" in capsys.readouterr().err
    # no stored start on the apex, and an energy that no state reaches moving forward: one line
    low = [
        "find-gait",
        "--urdf",
        robot,
        "--section",
        "apex",
        "--fix",
        "energy=100",
        "--scan-points",
        "16",
        "--quiet",
    ]
    assert main(low + ["--workers", "1"]) == 2
    assert "the held energy 100 J: no state of the scan's 16" in capsys.readouterr().err


def test_a_scan_with_a_free_parameter_ranks_by_newtons_equations_even_with_every_coordinate_held():
    body = load_body(EXAMPLES / "bounding_quadruped.urdf", {"back.attack": 0.3997, "front.attack": 0.33})
    layout = section(body, "apex")
    fix = {"z": 0.36, "theta": 0.0, "xdot": 1.5, "thetadot": 0.0}
    found = scan_body(layout, fix, points=64, free=1)
    assert len(found.points) == 1 and found.box == {}  # nothing to scan: the one state, its equation kept
    assert np.isfinite(found.residuals[0])
    P = StrideMap(layout)
    assert found.residuals[0] == pytest.approx(abs(P(found.points[0])[3] - 0.0), rel=1e-9)  # thetadot's row


def test_a_walker_searched_on_the_apex_without_a_start_is_told_to_pick_its_section(tmp_path, capsys):
    robot = without_start("compass_gait.urdf", tmp_path)
    assert main(["find-gait", "--urdf", str(robot), "--scan-points", "32", "--workers", "1", "--quiet"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "every one of the scan's 32 states on the section apex falls" in err[0]
    assert "--section touchdown:FOOT" in err[0]


@pytest.mark.slow  # four scans of 1024 states and their Newton runs
@pytest.mark.parametrize(
    "name, overrides, sec, mode, fix",
    [
        ("compass_gait.urdf", {}, "touchdown:right", ["right"], {}),
        ("simplest_walker.urdf", {}, "touchdown:right", ["right"], {}),
        ("slip_biped.urdf", {}, "midstance:left", ["left"], {"xdot": 1.1}),
        ("bounding_quadruped.urdf", {}, "apex", [], {"xdot": 1.5}),
    ],
)
def test_a_scan_finds_a_gait_of_every_example_without_its_stored_start(
    tmp_path, name, overrides, sec, mode, fix
):
    body = load_body(without_start(name, tmp_path), overrides)
    symmetry = None if name == "bounding_quadruped.urdf" else "left=right"
    start = search_start(body, sec, frozenset(mode), symmetry, fix, required=False)
    gait = search_body_gait(body, start)
    assert gait.success and gait.origin == "scan", gait.message
    assert gait.closure <= 1e-9 and gait.multipliers is not None
    x = dict(zip(gait.names, gait.x))
    if name == "compass_gait.urdf":
        # the independent formulation's Newton from the scan's gait (a_st, da_st, da_sw) stays there
        ours = np.array([x["right_hip"], x["left_hip"], x["right_hipdot"], x["left_hipdot"]])
        r = ref.compass_gait_fixed_point(x0=ours[[0, 2, 3]])
        np.testing.assert_allclose(ours, r["state"], atol=1e-7)
        np.testing.assert_allclose(
            np.sort_complex(gait.multipliers), np.sort_complex(r["multipliers"]), atol=1e-5
        )
    elif name == "simplest_walker.urdf":
        # Garcia's map (foot mass 0) from the scan's gait: within the file's mass ratio 1e-4
        r = ref.garcia_fixed_point([x["right_hip"], x["right_hipdot"]])
        np.testing.assert_allclose([x["right_hip"], x["right_hipdot"]], r["state"], atol=1e-4)
    else:
        # a conservative family at the held speed: the scan's gait is the stored start's
        stored = load_body(EXAMPLES / name, overrides)
        s = search_start(stored, sec, frozenset(mode), symmetry, fix)
        ref_gait = find_body_gait(
            stored, s.guess, section=sec, mode=frozenset(mode), fix=fix, symmetry=symmetry
        )
        np.testing.assert_allclose(gait.x, ref_gait.x, atol=1e-7)
        np.testing.assert_allclose(
            np.abs(gait.multipliers), np.abs(ref_gait.multipliers), rtol=1e-6, atol=1e-9
        )
    assert gait.gait_name == ("pronk" if name == "bounding_quadruped.urdf" else "walk")
