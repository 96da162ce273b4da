"""The atlas: its physics (cells are fixed points, a special point sits where its monitor changes
sign), the same table serial, on a process pool and on a real Dask cluster, a run killed with
SIGKILL and resumed, a store of another run refused, and bounded in-flight tasks."""

import os
import pickle
import shutil
import signal
import sqlite3
import subprocess
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest
from conftest import run_cli

import hopper_pin as hp
from hopper_pin.atlas.tasks import AtlasGrid, AtlasSettings, AtlasTask, Axis, fingerprint, run
from hopper_pin.errors import InputError
from hopper_pin.settings import NewtonOptions, Tolerances

needs_browser = pytest.mark.skipif(
    not (shutil.which("chromium") or shutil.which("chromium-browser"))
    and not os.environ.get("HOPPER_REQUIRE_BROWSER"),
    reason="headless Chromium not installed (Debian package chromium; .ci/run installs it)",
)

# CHLS at looser tolerances and a coarse scan: the same code paths as a full atlas, cheaply
GRID = ["--grid", "speed=4.9:5.1:2", "--grid", "hip.stiffness=9:11:2"]
FAST = ["--model", "chls", "--rtol", "1e-9", "--atol", "1e-11", "--tol", "1e-8", "--scan", "coarse",
        "--max-points", "5", "--quiet"]  # fmt: skip


def _rows(out: Path) -> list[dict]:
    import pyarrow.parquet as pq

    return pq.read_table(out / "atlas.parquet").to_pylist()


@pytest.fixture(scope="module")
def serial(tmp_path_factory):
    out = tmp_path_factory.mktemp("serial")
    r = run_cli("atlas", *FAST, *GRID, "--workers", "1", "--out", str(out))
    assert r.returncode == 0, r.stderr
    return out, _rows(out)


def test_axis_parse():
    a = Axis.parse("hip.stiffness=1:100:3:log")
    np.testing.assert_allclose(a.values, [1.0, 10.0, 100.0])
    np.testing.assert_allclose(Axis.parse("speed=2:10:5").values, [2, 4, 6, 8, 10])
    assert Axis.parse("d=0.1").values.tolist() == [0.1]
    for bad in ("speed", "speed=2:10", "speed=2:10:0", "speed=10:2:3", "speed=a:b:3", "k=0:1:3:log",
                "speed=1:2:3:lin", "speed=nan:2:3"):  # fmt: skip
        with pytest.raises(InputError, match="--grid"):
            Axis.parse(bad)
    with pytest.raises(InputError, match="2 or 3 axes"):
        AtlasGrid((Axis.parse("speed=2:3:2"),))
    with pytest.raises(InputError, match="each parameter once"):
        AtlasGrid((Axis.parse("speed=2:3:2"), Axis.parse("speed=4")))
    with pytest.raises(InputError, match="count >= 2"):
        AtlasGrid((Axis.parse("speed=2"), Axis.parse("d=0.1:0.2:2")))


def test_bad_command_lines_are_one_line_errors(tmp_path):
    out = str(tmp_path / "a")
    cases = {
        ("--grid", "speed=4:5:2"): "2 or 3 axes",
        ("--grid", "speed=4:5:2", "--grid", "hip.stifness=1:2:2"): "hip.stifness",
        ("--grid", "speed=4:500:2", "--grid", "d=0.1"): "speed",
        ("--grid", "speed=4:5:2", "--grid", "d=0.1", "--export", "xlsx"): "--export",
        ("--grid", "speed=4:5:2", "--grid", "d=0.1", "--scheduler", "http://x"): "--scheduler",
    }
    for args, needle in cases.items():
        r = run_cli("atlas", "--model", "chls", *args, "--out", out, "--quiet")
        assert r.returncode == 2 and needle in r.stderr and r.stderr.count("\n") == 1, r.stderr


def test_cells_are_fixed_points_and_the_special_point_is_where_the_force_changes_sign(serial):
    out, rows = serial
    cells = [r for r in rows if r["kind"] == "cell"]
    assert {(r["speed"], r["hip.stiffness"]) for r in cells} == {
        (s, k) for s in (4.9, 5.1) for k in (9.0, 11.0)
    }
    assert all(r["residual"] < 1e-8 and r["passive"] for r in cells)
    # an independent check: find_gait at one cell from the stored guess finds the same apex
    r = next(c for c in cells if c["speed"] == 5.1 and c["hip.stiffness"] == 11.0)
    hopper = hp.load("chls").with_parameters({"hip.stiffness": 11.0})
    gait = hp.find_gait(
        hopper,
        5.1,
        solver=NewtonOptions(tol=1e-8),
        tolerances=Tolerances(1e-9, 1e-11),
        analysis="fixed_point",
    )
    names = hopper.layout.section_names
    np.testing.assert_allclose(gait.x, [r[n] for n in names], atol=1e-6)
    # the NG point of the K_h = 9 slice: the minimum vertical force changes sign across it
    (ng,) = [r for r in rows if r["kind"] == "special" and r["label"] == "NG"]
    assert ng["hip.stiffness"] == 9.0 and 4.9 < ng["speed"] < 5.1 and abs(ng["min_grf_z"]) < 1e-3
    forces = [c["min_grf_z"] for c in cells if c["hip.stiffness"] == 9.0]
    assert forces[0] * forces[1] < 0
    for name in ("atlas.csv", "atlas.html", "map.png", "map.pdf"):
        assert (out / name).stat().st_size > 0
    html = (out / "atlas.html").read_text()
    assert "<script src=" not in html and "Plotly.restyle" in html  # self-contained, slice view


def test_process_pool_gives_the_same_table(serial, tmp_path):
    r = run_cli("atlas", *FAST, *GRID, "--workers", "2", "--out", str(tmp_path / "pool"))
    assert r.returncode == 0, r.stderr
    assert _rows(tmp_path / "pool") == serial[1]


def _dask(*args, cwd):
    return subprocess.Popen([str(Path(sys.executable).parent / "dask"), *args], cwd=cwd,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # fmt: skip


@pytest.mark.dask
def test_a_real_dask_cluster_gives_the_same_table(serial, tmp_path):
    pytest.importorskip("distributed")
    import json

    sched_file = tmp_path / "scheduler.json"
    procs = [_dask("scheduler", "--host", "127.0.0.1", "--port", "0", "--dashboard-address", "127.0.0.1:0",
                   "--scheduler-file", str(sched_file), cwd=tmp_path)]  # fmt: skip
    try:
        deadline = time.monotonic() + 60
        while not sched_file.exists() and time.monotonic() < deadline:
            time.sleep(0.1)
        address = json.loads(sched_file.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:")
        for _ in range(2):
            procs.append(_dask("worker", "--scheduler-file", str(sched_file), "--nthreads", "1", "--no-nanny",
                               "--host", "127.0.0.1", "--dashboard-address", "127.0.0.1:0", cwd=tmp_path))  # fmt: skip
        from distributed import Client

        with Client(address, timeout="30s") as client:
            client.wait_for_workers(2, timeout=60)
        r = run_cli("atlas", *FAST, *GRID, "--scheduler", address, "--out", str(tmp_path / "dask"))
        assert r.returncode == 0, r.stderr
        assert "2 worker(s)" in r.stdout
        assert _rows(tmp_path / "dask") == serial[1]
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
    assert all(p.poll() is not None for p in procs)


@pytest.mark.kill
def test_killed_with_sigkill_then_resumed_gives_the_same_table(serial, tmp_path):
    """The kill lands between the first and the second slice's commits: the store is polled
    every millisecond (the commits are about 0.2 s apart here, on the compiled core), and the
    count after the kill is what the resume must find."""
    out = tmp_path / "killed"
    cmd = [
        sys.executable,
        "-m",
        "hopper_pin.cli",
        "atlas",
        *FAST,
        *GRID,
        "--workers",
        "1",
        "--out",
        str(out),
    ]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    db = out / "atlas.sqlite"

    def stored(con) -> int:
        try:
            return con.execute("SELECT COUNT(*) FROM tasks").fetchone()[0]
        except sqlite3.OperationalError:  # the schema is not written yet
            return 0

    deadline = time.monotonic() + 120
    while not db.exists() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.001)
    con = sqlite3.connect(f"file:{db}?mode=ro", uri=True)
    try:
        while proc.poll() is None and time.monotonic() < deadline and stored(con) < 1:
            time.sleep(0.001)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
        done = stored(con)
    finally:
        con.close()
    assert done == 1, "the kill should land between the first and the second slice"
    r = run_cli("atlas", *FAST, *GRID, "--workers", "1", "--out", str(out))
    assert r.returncode == 0, r.stderr
    assert "resuming" in r.stdout and "1 of 2 slices stored" in r.stdout
    assert _rows(out) == serial[1]


def test_a_store_of_another_run_is_refused(serial, tmp_path):
    import shutil

    out = tmp_path / "copy"
    shutil.copytree(serial[0], out)
    r = run_cli(
        "atlas", *[a if a != "1e-8" else "1e-9" for a in FAST], *GRID, "--workers", "1", "--out", str(out)
    )
    assert r.returncode == 2 and "atlas.sqlite" in r.stderr and "another --out folder" in r.stderr


def test_in_flight_tasks_are_bounded():
    """However many tasks, at most ``in_flight`` are submitted and not yet consumed."""
    grid = AtlasGrid((Axis.parse("speed=4:5:2"), Axis.parse("d=0.1:0.2:200")))
    spec = hp.load("chls").spec
    tasks = [AtlasTask(spec, grid, AtlasSettings(), t) for t in range(grid.tasks)]
    lock, outstanding, peak, seen = threading.Lock(), [0], [0], []

    class Counting(ThreadPoolExecutor):
        def submit(self, fn, *args):
            with lock:
                outstanding[0] += 1
                peak[0] = max(peak[0], outstanding[0])
            return super().submit(fn, *args)

    def consume(task, rows):
        with lock:
            outstanding[0] -= 1
        seen.append(task.index)

    with Counting(3) as pool:
        run(tasks, consume, pool, in_flight=5, work=lambda task: [])
    assert sorted(seen) == list(range(200)) and peak[0] <= 5


def test_pictures_of_a_three_axis_grid(tmp_path):
    """One static map per value of the third axis, and a slider over it in the page; a cell is
    coloured by its most stable passive cycle and hatched when that cycle needs a pulling ground."""
    from hopper_pin.viz.atlas_plots import _maps, atlas_html, map_figures

    grid = AtlasGrid((Axis.parse("speed=2:4:3"), Axis.parse("d=0.1:0.2:2"), Axis.parse("trunk.mass=8:10:2")))
    rows = []
    for t in range(grid.tasks):
        others = grid.others(t)
        for i, v in enumerate(grid.axes[0].values):
            for n, (radius, force, passive) in enumerate(
                ((3.0 + i, -1.0, True), (2.0 + i, 1.0, others["d"] == 0.1))
            ):
                rows.append({"kind": "cell", "task": t, "cell": i, "solution": n, "branch": n, "speed": float(v),
                             **others, "z": 1.0, "mu0_abs": radius, "mu0_re": -radius, "mu0_im": 0.0,
                             "passive": passive, "min_grf_z": force, "period": 0.5})  # fmt: skip
    radius, pulling = _maps(rows, grid)
    assert radius.shape == (2, 2, 3)  # (third, second, first axis)
    # at d = 0.1 the stabler cycle (which pushes) is passive and chosen; at d = 0.2 only the pulling one
    np.testing.assert_array_equal(radius[:, 0, :], [[2.0, 3.0, 4.0]] * 2)
    np.testing.assert_array_equal(pulling[:, 1, :], np.ones((2, 3), bool))
    assert not pulling[:, 0, :].any()
    assert len(map_figures(rows, grid, "test", {"speed": "m/s"})) == 2
    page = atlas_html(rows, grid, "test", {"speed": "m/s"}, ["z"], tmp_path / "a.html").read_text()
    assert "trunk.mass = " in page and page.count('"method":"restyle"') == 2


@pytest.mark.kill
def test_ctrl_c_ends_the_run_and_its_workers_promptly(tmp_path):
    """SIGINT to the command's process group (a terminal's Ctrl-C): exit status 130 within
    seconds, though a slice takes longer (on the Python path: on the compiled core this atlas
    can end within the second the test waits), and no worker left behind."""
    out = tmp_path / "interrupted"
    cmd = [sys.executable, "-m", "hopper_pin.cli", "atlas", *FAST, *GRID, "--workers", "2", "--out", str(out),
           "--backend", "python"]  # fmt: skip
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True)
    deadline = time.monotonic() + 60
    while not (out / "atlas.sqlite").exists() and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(1.0)  # the workers are inside their first slice
    os.killpg(proc.pid, signal.SIGINT)
    try:
        _, err = proc.communicate(timeout=15)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        raise
    assert proc.returncode == 130, err
    assert b"the same command resumes" in err
    time.sleep(0.5)
    from test_viz import _session_pids

    left = _session_pids(proc.pid)
    assert not left, f"processes left in the session: {left}"


def test_a_second_run_into_the_same_folder_is_refused_while_the_first_writes(tmp_path):
    from hopper_pin.io import AtlasStore

    with AtlasStore(tmp_path, "abc"):
        with pytest.raises(InputError, match="another hopper atlas is writing"):
            AtlasStore(tmp_path, "abc")
    with AtlasStore(tmp_path, "abc") as store:  # free again once the first is closed
        assert store.done() == set()


def _hover_in_chromium(page: Path, where: tuple[float, float]) -> dict:
    """Open ``page`` in headless Chromium, move the mouse to the fraction ``where`` (x, y) of the
    map's plotting area (a real mouse event through the DevTools protocol) and return the slice
    diagram's data before and after."""
    import asyncio
    import json
    import re
    import tempfile
    import urllib.request

    from test_viz import CHROMIUM_FLAGS
    from tornado.websocket import websocket_connect

    async def session() -> dict:
        profile = tempfile.mkdtemp()
        chromium = shutil.which("chromium") or shutil.which("chromium-browser")
        proc = subprocess.Popen(
            [chromium, *CHROMIUM_FLAGS, f"--user-data-dir={profile}", "--remote-debugging-port=0",
             "--remote-debugging-address=127.0.0.1", "about:blank"],
            stderr=subprocess.PIPE, text=True,
        )  # fmt: skip
        try:
            for line in proc.stderr:
                found = re.search(r"DevTools listening on ws://127.0.0.1:(\d+)/", line)
                if found:
                    break
            listing = urllib.request.urlopen(f"http://127.0.0.1:{found.group(1)}/json", timeout=10).read()
            ws = await websocket_connect(
                next(t["webSocketDebuggerUrl"] for t in json.loads(listing) if t["type"] == "page")
            )
            count = 0

            async def call(method, **params):
                nonlocal count
                count += 1
                ws.write_message(json.dumps({"id": count, "method": method, "params": params}))
                while True:
                    msg = json.loads(await ws.read_message())
                    if msg.get("id") == count:
                        return msg["result"]

            async def value(js):
                return (await call("Runtime.evaluate", expression=js, returnByValue=True))["result"]["value"]

            await call(
                "Emulation.setDeviceMetricsOverride",
                width=1000,
                height=950,
                deviceScaleFactor=1,
                mobile=False,
            )
            await call("Page.navigate", url=page.as_uri())
            for _ in range(100):
                await asyncio.sleep(0.1)
                if await value("!!(window.Plotly && document.querySelector('.nsewdrag'))"):
                    break
            slice_x = "JSON.stringify((function(){var d=document.querySelector('.plotly-graph-div').data; return [d[d.length-2].x, d[d.length-2].y];})())"
            before = json.loads(await value(slice_x))
            box = await value("JSON.stringify(document.querySelector('.nsewdrag').getBoundingClientRect())")
            box = json.loads(box)
            x, y = box["left"] + where[0] * box["width"], box["top"] + where[1] * box["height"]
            for dx in (-2, 0, 1):
                await call("Input.dispatchMouseEvent", type="mouseMoved", x=x + dx, y=y + dx)
                await asyncio.sleep(0.3)
            return {"before": before, "after": json.loads(await value(slice_x))}
        finally:
            proc.terminate()
            proc.wait(timeout=10)

    return asyncio.run(session())


@pytest.mark.browser
@needs_browser
def test_hovering_a_cell_shows_its_slice_in_chromium(serial):
    """The page's slice diagram follows the mouse: hovering a cell of the second row of the map
    replaces the first slice's branch with the second's."""
    from hopper_pin.viz.atlas_plots import _slices

    out, rows = serial
    grid = AtlasGrid((Axis.parse(GRID[1]), Axis.parse(GRID[3])))
    slices = _slices(rows, grid)
    seen = _hover_in_chromium(out / "atlas.html", (0.25, 0.25))  # the top row: K_h = 11
    assert seen["before"] == [slices["0,0"]["x"], slices["0,0"]["y"]]
    assert seen["after"] == [slices["1,0"]["x"], slices["1,0"]["y"]] != seen["before"]


def test_a_failing_slice_is_a_row_not_the_end_of_the_atlas():
    from hopper_pin.atlas.tasks import solve_slice

    grid = AtlasGrid((Axis.parse("speed=4.9:5.1:2"), Axis.parse("leg.rest=-1")))
    (row,) = solve_slice(AtlasTask(hp.load("chls").spec, grid, AtlasSettings(), 0))
    assert row["kind"] == "error" and "leg" in row["label"] and row["leg.rest"] == -1.0
    # the command refuses such a grid before any work
    r = run_cli("atlas", "--model", "chls", "--grid", "speed=4.9:5.1:2", "--grid", "leg.rest=-1", "--quiet")
    assert r.returncode == 2 and "--grid leg.rest: the model refuses -1" in r.stderr


def test_the_backend_travels_with_the_task_not_the_fingerprint():
    """A remote Dask worker has its own environment: the driver's backend is in the settings the
    task carries; the store's fingerprint leaves it out (the two paths agree to 1e-10)."""
    settings = AtlasSettings(backend="python")
    assert "backend" not in settings.to_json()
    spec = hp.load("chls").spec
    grid = AtlasGrid((Axis.parse("speed=4.8:5.2:2"), Axis.parse("hip.stiffness=9:11:2")))
    assert fingerprint(spec, grid, settings) == fingerprint(spec, grid, AtlasSettings(backend="compiled"))
    one = AtlasTask(spec, grid, AtlasSettings(rtol=1e-6, atol=1e-8, tol=1e-8, backend="python"), 0)
    assert pickle.loads(pickle.dumps(one)).settings.backend == "python"
