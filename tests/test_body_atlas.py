"""A body's atlas: the compass gait over the slope and the hip mass. Its physics (every cell a
periodic gait that ``find_body_gait`` finds alone from the file's stored start, the speed growing
with the slope, the period doubling between the cells where the walk loses its stability), its
store (a body's meta, a second run adds nothing), its pictures, the tasks as plain data, the
command line's refusals (one line, status 2) and, on a real Dask LocalCluster, the same table."""

from __future__ import annotations

import json
import pickle
import sqlite3
from pathlib import Path

import numpy as np
import pytest
from conftest import run_cli

import hopper_pin as hp
from hopper_pin.atlas import AtlasGrid, AtlasSettings, Axis, BodyAtlasSpec, BodyAtlasTask
from hopper_pin.continuation import LABELS
from hopper_pin.errors import InputError
from hopper_pin.gaits import search_start

ROBOT = Path(__file__).resolve().parent.parent / "robots" / "examples" / "compass_gait.urdf"
SLOPES = (0.072, 0.08)
MASSES = (10.0, 12.0)
GRID = ["--grid", "ground.slope=0.072:0.08:2", "--grid", "hip.mass=10:12:2"]
# looser integration than a body's default (1e-10, 1e-12) and steps below one grid interval's
# arclength: the same code paths as a full atlas, cheaply
FAST = [
    "--urdf",
    str(ROBOT),
    "--rtol",
    "1e-8",
    "--atol",
    "1e-10",
    "--ds",
    "0.02",
    "--ds-max",
    "0.05",
    "--quiet",
]
RTOL, ATOL = 1e-8, 1e-10


def _rows(out: Path) -> list[dict]:
    import pyarrow.parquet as pq

    return pq.read_table(out / "atlas.parquet").to_pylist()


def _stored(out: Path) -> tuple[dict, int]:
    """The store's description of the run and its number of rows."""
    with sqlite3.connect(f"file:{out / 'atlas.sqlite'}?mode=ro", uri=True) as con:
        (meta,) = con.execute("SELECT value FROM meta WHERE key = 'run'").fetchone()
        (count,) = con.execute("SELECT COUNT(*) FROM rows").fetchone()
    return json.loads(meta), count


@pytest.fixture(scope="module")
def atlas(tmp_path_factory):
    out = tmp_path_factory.mktemp("body_atlas")
    r = run_cli("atlas", *FAST, *GRID, "--workers", "2", "--out", str(out))
    assert r.returncode == 0, r.stderr
    return out, _rows(out), r.stdout


def test_every_cell_is_a_periodic_gait_that_find_body_gait_finds_alone(atlas):
    _, rows, _ = atlas
    cells = [r for r in rows if r["kind"] == "cell"]
    assert sorted((r["ground.slope"], r["hip.mass"]) for r in cells) == [
        (s, m) for s in SLOPES for m in MASSES
    ]
    for r in cells:
        assert r["periodic"] and r["closure"] <= 1e-6 and r["residual"] < 1e-8
        assert r["gait"] == "walk" and r["footfalls"] == "[right] left+&right- right+&left-"
        body = hp.load_body(ROBOT, overrides={"ground.slope": r["ground.slope"], "hip.mass": r["hip.mass"]})
        start = search_start(body)
        gait = hp.find_body_gait(
            body, start.guess, section=start.section, mode=start.mode, symmetry=start.symmetry, fix=start.fix,
            rtol=RTOL, atol=ATOL,
        )  # fmt: skip
        assert gait.success and gait.gait_name == r["gait"] and gait.footfalls.sequence == r["footfalls"]
        np.testing.assert_allclose(gait.x, [r[n] for n in gait.names], rtol=0, atol=1e-8)
        mu = [complex(r[f"mu{i}_re"], r[f"mu{i}_im"]) for i in range(len(gait.multipliers))]
        np.testing.assert_allclose(np.sort_complex(mu), np.sort_complex(gait.multipliers), atol=1e-6)
        assert r.get(f"mu{len(mu)}_abs") is None  # the same number of nontrivial multipliers
        assert r["stable"] == bool(gait.stable) and r["unstable"] == int(np.sum(np.abs(gait.multipliers) > 1))
        assert r["period"] == pytest.approx(gait.period, rel=1e-8)


def test_the_walk_speeds_up_down_a_steeper_slope(atlas):
    """Goswami, Thuilot and Espiau: the steeper the slope, the faster the walk (and the longer
    the step: the legs' angle at the heel strike grows)."""
    _, rows, _ = atlas
    for mass in MASSES:
        line = sorted(
            (r["ground.slope"], r["xdot"], r["right_hip"])
            for r in rows
            if r["kind"] == "cell" and r["hip.mass"] == mass
        )
        assert all(a[1] < b[1] and a[2] < b[2] for a, b in zip(line, line[1:])), line


def test_the_period_doubling_lies_where_the_walk_loses_its_stability(atlas):
    """Each slice's walk is stable at the slope 0.072 and unstable at 0.08: its one special point
    inside the grid is the period doubling, a multiplier at -1 between the stable and the unstable
    cell (Goswami, Thuilot and Espiau's first bifurcation of the compass gait)."""
    _, rows, _ = atlas
    specials = [r for r in rows if r["kind"] == "special"]
    assert all(r["label"] in LABELS for r in specials)
    for mass in MASSES:
        cells = sorted(
            (r for r in rows if r["kind"] == "cell" and r["hip.mass"] == mass), key=lambda r: r["cell"]
        )
        assert cells[0]["stable"] and not cells[-1]["stable"]
        (pd,) = [r for r in specials if r["hip.mass"] == mass]
        assert pd["label"] == "PD" and pd["periodic"]
        assert abs(pd["mu0_re"] + 1.0) < 1e-6 and abs(pd["mu0_im"]) < 1e-9
        k = next(i for i, c in enumerate(cells) if not c["stable"])
        assert cells[k - 1]["ground.slope"] < pd["ground.slope"] < cells[k]["ground.slope"]
        assert cells[k - 1]["mu0_re"] > -1.0 > cells[k]["mu0_re"]


def test_the_store_says_it_is_a_body_and_a_second_run_adds_nothing(atlas):
    out, rows, stdout = atlas
    meta, count = _stored(out)
    assert meta["kind"] == "body" and meta["model"] == "compass_gait"
    assert meta["section"] == "touchdown:right" and meta["feet_down"] == ["right"]
    assert meta["symmetry"] == "left=right" and meta["fixed"] == {} and meta["contact"] == "unilateral"
    assert meta["robot"]["sha256"] == hp.load_body(ROBOT).description.sha256
    assert list(meta["coordinates"]) == _section_names()
    assert meta["units"]["ground.slope"] == "rad" and meta["units"]["hip.mass"] == "kg"
    assert "4 periodic gait(s) in 4 cell(s), 2 stable (walk in 4); 2 special point(s)" in stdout
    r = run_cli("atlas", *FAST, *GRID, "--workers", "1", "--out", str(out))
    assert r.returncode == 0, r.stderr
    assert "2 of 2 slices stored, 0 to go" in r.stdout
    assert _stored(out)[1] == count and _rows(out) == rows
    for name in ("atlas.csv", "map.png", "gaits.png", "gaits.pdf", "atlas.html"):
        assert (out / name).stat().st_size > 0
    page = (out / "atlas.html").read_text()
    assert "walk [right] left+" in page and "Plotly.restyle" in page and "<script src=" not in page


def _section_names() -> list[str]:
    from hopper_pin.hybrid import Section
    from hopper_pin.maps import BodySection

    body = hp.load_body(ROBOT)
    start = search_start(body)
    return list(BodySection(body, Section.parse(start.section, body), start.mode).names)


def test_a_task_is_plain_data_and_its_gait_map_colours_the_walk():
    from hopper_pin.viz.atlas_plots import gait_cells

    body = hp.load_body(ROBOT)
    spec = BodyAtlasSpec.of(body, search_start(body))
    grid = AtlasGrid((Axis.parse("ground.slope=0.072:0.08:2"), Axis.parse("hip.mass=10:12:2")))
    task = BodyAtlasTask(spec, grid, AtlasSettings(rtol=RTOL, atol=ATOL), 1)
    data = pickle.dumps(task)
    assert b"pinocchio" not in data and len(data) < 100_000
    pieces = pickle.loads(data).slice_problem()
    assert pieces.home == pytest.approx(0.05235987755982988)
    assert pieces.problem.body.value("hip.mass") == 12.0
    rows = [{"kind": "cell", "task": t, "cell": i, "hip.mass": m, "periodic": True, "stable": i == 0,
             "gait": "walk", "mu0_abs": 0.5 + i} for t, m in enumerate(MASSES) for i in range(2)]  # fmt: skip
    code, unstable, names = gait_cells(rows, grid)
    assert names == ["walk"] and code.shape == (1, 2, 2) and (code == 0).all()
    np.testing.assert_array_equal(unstable[0], [[False, True]] * 2)


def test_bad_grids_and_options_are_one_line_errors(tmp_path):
    out = str(tmp_path / "a")
    slope = ["--grid", "ground.slope=0.04:0.06:2"]
    cases = {
        ("--grid", "ground.slop=0.04:0.06:2", "--grid", "hip.mass=10"): "--grid ground.slop: 'ground.slop'",
        ("--grid", "speed=1:2:2", "--grid", "hip.mass=10"): "--fix xdot",
        (*slope, "--grid", "left_leg.mass=5:6:2"): "--symmetry none",
        (*slope, "--grid", "ground.slope,hip.mass=10:11:2"): "each parameter once",
        (*slope, "--grid", "hip.mass=-1:10:2"): "--grid hip.mass: the body refuses -1",
        (*slope, "--grid", "hip.mass=10", "--scan", "coarse"): "--scan",
        (*slope, "--grid", "hip.mass=10", "--stance", "middle"): "--stance",
        (*slope, "--grid", "hip.mass=10", "--ds", "0"): "--ds",
        (*slope, "--grid", "hip.mass=10", "--backend", "generated"): "--backend generated",
    }
    for args, needle in cases.items():
        r = run_cli("atlas", "--urdf", str(ROBOT), *args, "--out", out, "--quiet")
        assert r.returncode == 2 and needle in r.stderr and r.stderr.count("\n") == 1, (args, r.stderr)
    r = run_cli("atlas", "--model", "chls", "--grid", "speed=4:5:2", "--grid", "d=0.1", "--stance", "left",
                "--out", out, "--quiet")  # fmt: skip
    assert r.returncode == 2 and "--stance: an option of bodies" in r.stderr
    with pytest.raises(InputError, match="--grid left_leg.mass=6"):
        BodyAtlasSpec.of(hp.load_body(ROBOT), search_start(hp.load_body(ROBOT))).check(
            AtlasGrid((Axis.parse("ground.slope=0.04:0.06:2"), Axis.parse("left_leg.mass=5:6:2")))
        )


def test_legs_that_move_together_keep_the_symmetry():
    """An axis of several parameters joined by commas (both legs' masses) passes the symmetry's
    check that one leg's mass alone fails, and the slice's body carries both."""
    from hopper_pin.cli.command import parse

    invocation = parse(["atlas", "--urdf", str(ROBOT), "--grid", "ground.slope=0.04:0.06:2", "--grid",
                        "left_leg.mass,right_leg.mass=5:6:2", "--symmetry", "left=right", "--quiet"])  # fmt: skip
    s = invocation.settings
    assert s.body and s.robot.symmetry == "left=right" and s.grid.tasks == 2
    body = s.task(s.robot, s.grid, s.settings, 1).slice_problem().problem.body
    assert body.value("left_leg.mass") == body.value("right_leg.mass") == 6.0


@pytest.mark.dask
def test_a_dask_local_cluster_gives_the_same_table(atlas, tmp_path):
    pytest.importorskip("distributed")
    out, rows, _ = atlas
    r = run_cli(
        "atlas", *FAST, *GRID, "--scheduler", "local", "--workers", "2", "--out", str(tmp_path / "dask")
    )
    assert r.returncode == 0, r.stderr
    assert "2 worker(s)" in r.stdout
    assert _rows(tmp_path / "dask") == rows
