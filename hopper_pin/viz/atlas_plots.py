"""Pictures of an atlas: the stability map over the first two axes, static and interactive, and
a body's gait map.

A cell's colour is the spectral radius (the largest multiplier magnitude without the energy
one; log scale) of its most stable cycle (a hopper's passive cycle, a body's periodic gait); a
cell without one is left blank; a hopper's cell whose chosen cycle needs a pulling ground
(minimum vertical ground force below 0) is hatched. A body's gait map colours each cell by the
name of its most stable gait (``walk``, ``run``, ``bound``, ...), hatched where that gait is
unstable. With a third axis there is one map per value of it (a slider in the HTML page).
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.colors import BoundaryNorm, ListedColormap, LogNorm
from matplotlib.figure import Figure
from matplotlib.patches import Patch

from hopper_pin.atlas.grid import AtlasGrid
from hopper_pin.atlas.slices import is_cycle

LEGENDS = {
    False: (
        "blank: no passive cycle; hatched: the ground must pull",
        "blank, no passive cycle; hatched, the ground must pull; hover a cell for its cycle and its slice below",
    ),
    True: (
        "blank: no periodic gait",
        "blank, no periodic gait; hover a cell for its gait and its slice below",
    ),
}
"""The maps' legends (static, HTML) of a hopper's atlas (``False``) and a body's (``True``)."""


def best_cycles(rows: Sequence[dict], grid: AtlasGrid) -> dict[tuple[int, ...], dict]:
    """Per cell index ``(i, j[, k])`` the cycle (a hopper's passive cycle, a body's periodic gait)
    with the smallest spectral radius."""
    index = _indexer(grid)
    best: dict[tuple[int, ...], dict] = {}
    for r in rows:
        if not is_cycle(r) or r.get("mu0_abs") is None:
            continue
        key = index(r)
        if key not in best or r["mu0_abs"] < best[key]["mu0_abs"]:
            best[key] = r
    return best


def _indexer(grid: AtlasGrid):
    lookups = [{float(v): n for n, v in enumerate(a.values)} for a in grid.axes[1:]]

    def index(r: dict) -> tuple[int, ...]:
        return (int(r["cell"]), *(lk[float(r[a.name])] for lk, a in zip(lookups, grid.axes[1:])))

    return index


def _edges(values: np.ndarray, log: bool) -> np.ndarray:
    v = np.log(values) if log else values
    if len(v) == 1:
        e = np.array([v[0] - 0.5, v[0] + 0.5])
    else:
        mid = (v[1:] + v[:-1]) / 2
        e = np.concatenate(([v[0] - (mid[0] - v[0])], mid, [v[-1] + (v[-1] - mid[-1])]))
    return np.exp(e) if log else e


def _maps(rows: Sequence[dict], grid: AtlasGrid) -> tuple[np.ndarray, np.ndarray]:
    """Spectral radius (nan: no passive cycle) and the negative-force flag, shape (k, j, i)."""
    shape = [a.count for a in grid.axes]
    while len(shape) < 3:
        shape.append(1)
    radius = np.full(shape, np.nan)
    pulling = np.zeros(shape, dtype=bool)
    for key, r in best_cycles(rows, grid).items():
        key = key + (0,) * (3 - len(key))
        radius[key] = r["mu0_abs"]
        pulling[key] = r.get("min_grf_z") is not None and r["min_grf_z"] < 0
    return radius.transpose(2, 1, 0), pulling.transpose(2, 1, 0)


def _label(name: str, units: dict[str, str]) -> str:
    unit = units.get(name, "")
    return f"{name} ({unit})" if unit else name


def map_figures(
    rows: Sequence[dict], grid: AtlasGrid, title: str, units: dict[str, str], *, body: bool = False
) -> list[Figure]:
    """One static map per value of the third axis (one map for two axes); ``body``: the legend of
    a body's atlas."""
    radius, pulling = _maps(rows, grid)
    a0, a1 = grid.axes[0], grid.axes[1]
    x, y = _edges(a0.values, a0.log), _edges(a1.values, a1.log)
    finite = radius[np.isfinite(radius)]
    norm = LogNorm(max(finite.min(), 1e-3), max(finite.max(), finite.min() * 10)) if finite.size else None
    figs = []
    for k in range(radius.shape[0]):
        fig = Figure(figsize=(7.0, 5.0), layout="constrained")
        ax = fig.subplots()
        mesh = ax.pcolormesh(x, y, np.ma.masked_invalid(radius[k]), norm=norm, cmap="viridis")
        for j, i in zip(*np.nonzero(pulling[k])):
            ax.fill_between([x[i], x[i + 1]], y[j], y[j + 1], facecolor="none", edgecolor="red",
                            hatch="///", linewidth=0)  # fmt: skip
        if finite.size:
            fig.colorbar(mesh, ax=ax, label="spectral radius (energy multiplier left out)")
        ax.set_xscale("log" if a0.log else "linear")
        ax.set_yscale("log" if a1.log else "linear")
        ax.set_xlabel(_label(a0.name, units))
        ax.set_ylabel(_label(a1.name, units))
        sub = "" if len(grid.axes) < 3 else f", {grid.axes[2].name} = {grid.axes[2].values[k]:.6g}"
        ax.set_title(f"{title}{sub}\n{LEGENDS[body][0]}", fontsize=9)
        figs.append(fig)
    return figs


def gait_cells(rows: Sequence[dict], grid: AtlasGrid) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """Per cell (shape (k, j, i)) the index of the gait name of its most stable periodic gait (the
    smallest spectral radius; -1: none), whether that gait is unstable, and the names."""
    index = _indexer(grid)
    best: dict[tuple[int, ...], dict] = {}
    for r in rows:
        if not is_cycle(r):
            continue
        key = index(r)
        radius = r.get("mu0_abs")
        radius = np.inf if radius is None else radius
        if key not in best or radius < best[key][0]:
            best[key] = (radius, r)
    names = sorted({r.get("gait") or "other" for _, r in best.values()})
    shape = [a.count for a in grid.axes] + [1] * (3 - len(grid.axes))
    code, unstable = np.full(shape, -1), np.zeros(shape, dtype=bool)
    for key, (_, r) in best.items():
        key = key + (0,) * (3 - len(key))
        code[key] = names.index(r.get("gait") or "other")
        unstable[key] = not r.get("stable")
    return code.transpose(2, 1, 0), unstable.transpose(2, 1, 0), names


def gait_figures(rows: Sequence[dict], grid: AtlasGrid, title: str, units: dict[str, str]) -> list[Figure]:
    """A body's gait maps, one per value of the third axis: each cell coloured by the name of its
    most stable periodic gait (``gait`` of the rows), hatched where that gait is unstable (a
    multiplier outside the unit circle), blank without one."""
    code, unstable, names = gait_cells(rows, grid)
    a0, a1 = grid.axes[0], grid.axes[1]
    x, y = _edges(a0.values, a0.log), _edges(a1.values, a1.log)
    colours = [f"C{n % 10}" for n in range(max(1, len(names)))]
    cmap, norm = ListedColormap(colours), BoundaryNorm(np.arange(len(colours) + 1) - 0.5, len(colours))
    figs = []
    for k in range(code.shape[0]):
        fig = Figure(figsize=(7.0, 5.0), layout="constrained")
        ax = fig.subplots()
        ax.pcolormesh(x, y, np.ma.masked_less(code[k], 0), cmap=cmap, norm=norm)
        for j, i in zip(*np.nonzero(unstable[k])):
            ax.fill_between([x[i], x[i + 1]], y[j], y[j + 1], facecolor="none", edgecolor="black",
                            hatch="xx", linewidth=0)  # fmt: skip
        if names:
            ax.legend(handles=[Patch(color=c, label=n) for c, n in zip(colours, names)], loc="upper right")
        ax.set_xscale("log" if a0.log else "linear")
        ax.set_yscale("log" if a1.log else "linear")
        ax.set_xlabel(_label(a0.name, units))
        ax.set_ylabel(_label(a1.name, units))
        sub = "" if len(grid.axes) < 3 else f", {grid.axes[2].name} = {grid.axes[2].values[k]:.6g}"
        ax.set_title(f"{title}{sub}\ncolour: the most stable gait; hatched: unstable; blank: no periodic gait",
                     fontsize=9)  # fmt: skip
        figs.append(fig)
    return figs


def _hover(r: dict, names: Sequence[str], section: Sequence[str]) -> str:
    mus = []
    n = 0
    while f"mu{n}_re" in r:
        re, im = r[f"mu{n}_re"], r[f"mu{n}_im"]
        mus.append(f"{re:.4g}{im:+.3g}i" if im else f"{re:.4g}")
        n += 1
    lines = [", ".join(f"{a} = {r[a]:.5g}" for a in names)]
    where = "section" if "gait" in r else "apex"
    lines.append(f"{where}: " + ", ".join(f"{s} = {r[s]:.5g}" for s in section if r.get(s) is not None))
    lines.append("multipliers: " + ", ".join(mus))
    if "gait" in r:  # a body's gait
        lines.append(
            f"{r['gait'] or 'no name'} {r['footfalls']}; period {r['period']:.4g} s, closure {r['closure']:.2g}"
        )
    else:
        lines.append(f"period {r['period']:.4g} s, min vertical force {r['min_grf_z']:.4g} N")
    return "<br>".join(lines)


def atlas_html(rows: Sequence[dict], grid: AtlasGrid, title: str, units: dict[str, str],
               section: Sequence[str], path: str | Path, *, body: bool = False) -> Path:  # fmt: skip
    """A self-contained page (plotly.js inline, no network): the stability map with hover text
    (the fixed point and its multipliers; a body's gait and footfalls), hatching where the ground
    must pull, a slider over a third axis, and below it the branch diagram (spectral radius
    against the first axis) of the slice under the cursor; ``body``: the legend of a body's atlas."""
    import plotly.graph_objects as go
    from plotly.subplots import make_subplots

    radius, pulling = _maps(rows, grid)
    best = best_cycles(rows, grid)
    a0, a1 = grid.axes[0], grid.axes[1]
    x, y = a0.values, a1.values
    xe, ye = _edges(x, a0.log), _edges(y, a1.log)
    fig = make_subplots(rows=2, cols=1, row_heights=[0.65, 0.35], vertical_spacing=0.12)
    finite = radius[np.isfinite(radius)]
    lo, hi = (np.log10(finite.min()), np.log10(finite.max())) if finite.size else (0.0, 1.0)
    names = grid.names
    per_k = 2  # traces per map: the heatmap and its hatching
    for k in range(radius.shape[0]):
        text = [["" for _ in x] for _ in y]
        for key, r in best.items():
            kk = key[2] if len(key) > 2 else 0
            if kk == k:
                text[key[1]][key[0]] = _hover(r, names, section)
        z = np.where(
            np.isfinite(radius[k]), np.log10(np.where(np.isfinite(radius[k]), radius[k], 1.0)), np.nan
        )
        fig.add_trace(go.Heatmap(x=x, y=y, z=z, text=text, hoverinfo="text", zmin=lo, zmax=max(hi, lo + 1e-9),
                                 colorscale="Viridis", visible=k == 0,
                                 colorbar={"title": "log10 radius", "len": 0.6, "y": 0.75}),
                      row=1, col=1)  # fmt: skip
        hx, hy = [], []
        for j, i in zip(*np.nonzero(pulling[k])):
            for t in np.linspace(0, 1, 4)[:-1]:  # three diagonal strokes per cell
                hx += [xe[i] + t * (xe[i + 1] - xe[i]), xe[i + 1], None]
                hy += [ye[j], ye[j + 1] - t * (ye[j + 1] - ye[j]), None]
        fig.add_trace(go.Scatter(x=hx, y=hy, mode="lines", line={"color": "red", "width": 1}, hoverinfo="skip",
                                 name="ground must pull", visible=k == 0, showlegend=k == 0),
                      row=1, col=1)  # fmt: skip
    slices = _slices(rows, grid)
    first = slices[min(slices, key=lambda key: tuple(map(int, key.split(","))))] if slices else None
    fig.add_trace(go.Scatter(x=first["x"] if first else [], y=first["y"] if first else [], mode="lines+markers",
                             name="slice", showlegend=False), row=2, col=1)  # fmt: skip
    fig.add_trace(go.Scatter(x=first["special"][0] if first else [], y=first["special"][1] if first else [],
                             text=first["special"][2] if first else [], mode="markers+text",
                             textposition="top center", name="special", showlegend=False,
                             marker={"symbol": "diamond", "size": 9, "color": "black"}), row=2, col=1)  # fmt: skip
    ntr = per_k * radius.shape[0]
    if radius.shape[0] > 1:
        a2 = grid.axes[2]
        steps = []
        for k, v in enumerate(a2.values):
            vis = [kk == k for kk in range(radius.shape[0]) for _ in range(per_k)] + [True, True]
            steps.append({"method": "restyle", "args": [{"visible": vis}], "label": f"{v:.4g}"})
        fig.update_layout(sliders=[{"steps": steps, "currentvalue": {"prefix": f"{a2.name} = "}, "y": -0.05}])
    fig.update_xaxes(title_text=_label(a0.name, units), type="log" if a0.log else "linear", row=1, col=1)
    fig.update_yaxes(title_text=_label(a1.name, units), type="log" if a1.log else "linear", row=1, col=1)
    fig.update_xaxes(title_text=_label(a0.name, units), type="log" if a0.log else "linear", row=2, col=1)
    fig.update_yaxes(title_text="spectral radius", type="log", row=2, col=1)
    fig.update_layout(title=f"{title}: {LEGENDS[body][1]}", height=900)
    fig.update_layout(legend={"orientation": "h", "x": 0.0, "y": 1.04})
    post = (
        _SLICE_SCRIPT.replace("__SLICES__", json.dumps(slices))
        .replace("__FIRST__", str(ntr))
        .replace("__PER_K__", str(per_k))
    )
    path = Path(path)
    fig.write_html(path, include_plotlyjs=True, full_html=True, post_script=post)
    return path


def _slices(rows: Sequence[dict], grid: AtlasGrid) -> dict[str, dict]:
    """Per slice ``"j,k"``: its fixed points (first-axis value, spectral radius) in branch
    order, with None between branches, and its special points with their labels."""
    index = _indexer(grid)
    a0 = grid.axes[0].name
    out: dict[str, dict] = {}
    for r in rows:
        if r["kind"] == "empty" or r.get("mu0_abs") is None:
            continue
        j = index({**r, "cell": 0})[1:]
        key = ",".join(map(str, (*j, 0)[:2]))
        s = out.setdefault(key, {"branches": {}, "special": [[], [], []]})
        if r["kind"] == "special":
            s["special"][0].append(r[a0])
            s["special"][1].append(r["mu0_abs"])
            s["special"][2].append(r["label"])
        else:
            s["branches"].setdefault(str(r["branch"]), []).append((r[a0], r["mu0_abs"]))
    for s in out.values():
        xs, ys = [], []
        for pts in s["branches"].values():
            pts.sort()
            xs += [p[0] for p in pts] + [None]
            ys += [p[1] for p in pts] + [None]
        s["x"], s["y"] = xs, ys
        del s["branches"]
    return out


_SLICE_SCRIPT = """
var gd = document.getElementById('{plot_id}');
var slices = __SLICES__;
gd.on('plotly_hover', function (ev) {
  var p = ev.points[0];
  if (!p.data || p.data.type !== 'heatmap') { return; }
  var k = Math.floor(p.curveNumber / __PER_K__);  // the map of the third axis's k-th value
  var j = (p.pointIndex || p.pointNumber)[0];  // the heatmap's row: the second axis's index
  var s = slices[j + ',' + k];
  if (!s) { return; }
  Plotly.restyle(gd, {x: [s.x, s.special[0]], y: [s.y, s.special[1]], text: [[], s.special[2]]},
                 [__FIRST__, __FIRST__ + 1]);
});
"""
