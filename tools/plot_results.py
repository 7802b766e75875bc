#!/usr/bin/python3
"""Figures of a trackbed run (issue 7 item 7), with Debian's matplotlib and numpy.

Usage: /usr/bin/python3 tools/plot_results.py OUT_DIR

Reads OUT_DIR/timeseries.csv, cycles.csv, summary.json and, for the track
model, the side-view frames chains_NNNNNN.csv and substructure_NNNNNN.csv
(their times from force_chains.pvd and substructure.pvd); writes PNGs to
OUT_DIR/figures/:
  settlement.png    (a) sleeper, (b) embankment-top and (c) foundation-top
                    settlement vs load cycles (cf. the reference study's Fig. 13)
  load.png          the load history on the sleeper (track and FEM runs)
  force_chains.png  side-view force chains at the minimum and maximum load of the
                    first and the last cycle, width and colour by the normal
                    force (cf. Fig. 14)
  substructure.png  contours of the vertical stress change and of the accumulated
                    equivalent plastic strain over the mesh section, at the
                    maximum load of the last cycle and at the end (cf. Figs. 15-16)
  energy.png        DEM energies (DEM-only runs)
  section.png       a track section's (several sleepers under a rail): (a) each
                    rail seat's force over time with its peak share of a wheel and
                    the beam on the measured track's share, (b) each sleeper's
                    settlement, (c) the rail's deflection line at the frames

Every input but timeseries.csv is optional, and so is every summary.json key:
what is missing is not drawn. A figure that fails is reported on stderr, the
others are still written, and the exit status is then 1.
"""
import csv
import glob
import json
import math
import os
import re
import sys
import traceback
import xml.etree.ElementTree as ET

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib import colors as mcolors  # noqa: E402
from matplotlib import tri as mtri  # noqa: E402
from matplotlib.collections import LineCollection  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.patches import PathPatch, Polygon, Rectangle  # noqa: E402
from matplotlib.path import Path  # noqa: E402
from matplotlib.ticker import FuncFormatter, MaxNLocator  # noqa: E402

DPI = 130
plt.rcParams.update({
    "font.size": 10,
    "axes.titlesize": 10.5,
    "axes.labelsize": 10,
    "legend.fontsize": 8.5,
    "xtick.labelsize": 9,
    "ytick.labelsize": 9,
    "axes.formatter.useoffset": False,
})


# ---------------------------------------------------------------- reading

def read_csv(path):
    """Columns of a CSV file as float arrays ({} when absent or unreadable)."""
    try:
        with open(path, newline="") as f:
            rows = list(csv.reader(f))
    except OSError:
        return {}
    if not rows:
        return {}
    header = [h.strip() for h in rows[0]]
    cols = {h: [] for h in header}
    for r in rows[1:]:
        if not r:
            continue
        for h, v in zip(header, r):
            try:
                cols[h].append(float(v))
            except ValueError:
                cols[h].append(math.nan)
        for h in header[len(r):]:
            cols[h].append(math.nan)
    return {h: np.asarray(v, dtype=float) for h, v in cols.items()}


def read_summary(out):
    try:
        with open(os.path.join(out, "summary.json")) as f:
            s = json.load(f)
        return s if isinstance(s, dict) else {}
    except (OSError, ValueError):
        return {}


def frame_number(name):
    m = re.findall(r"(\d+)", os.path.basename(name))
    return int(m[-1]) if m else None


def read_pvd(path):
    """{frame number: time} from a ParaView collection's DataSets."""
    times = {}
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError):
        return times
    for ds in root.iter("DataSet"):
        n = frame_number(ds.get("file", ""))
        try:
            t = float(ds.get("timestep"))
        except (TypeError, ValueError):
            continue
        if n is not None:
            times[n] = t
    return times


def frames(out, prefix, pvd):
    """[(number, path, time or None)] of OUT/prefix_NNNNNN.csv, by number.

    The time is the pvd's; the chains and the substructure frames are written
    together under one number, so the other collection stands in for a missing one.
    """
    times = {}
    for other in ("force_chains.pvd", "substructure.pvd"):
        if other != pvd:
            times.update(read_pvd(os.path.join(out, other)))
    times.update(read_pvd(os.path.join(out, pvd)))
    res = []
    for p in glob.glob(os.path.join(out, prefix + "_*.csv")):
        n = frame_number(p)
        if n is not None:
            res.append((n, p, times.get(n)))
    res.sort()
    return res


def num(summary, key):
    v = summary.get(key)
    try:
        v = float(v)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None


def polygon(summary, key):
    """Nx2 corners of a flat x0, z0, x1, z1, ... list, counter-clockwise (None if absent)."""
    v = summary.get(key)
    try:
        a = np.asarray(v, dtype=float).reshape(-1, 2)
    except (TypeError, ValueError):
        return None
    if len(a) < 3 or not np.all(np.isfinite(a)):
        return None
    area = 0.5 * np.sum(a[:, 0] * np.roll(a[:, 1], -1) - np.roll(a[:, 0], -1) * a[:, 1])
    return a if area >= 0 else a[::-1]


def box(summary, key):
    """Corners of an [xmin, zmin, xmax, zmax] box, counter-clockwise (None if absent)."""
    v = summary.get(key)
    try:
        x0, z0, x1, z1 = (float(u) for u in v)
    except (TypeError, ValueError):
        return None
    if not all(math.isfinite(u) for u in (x0, z0, x1, z1)) or x1 <= x0 or z1 <= z0:
        return None
    return np.array([[x0, z0], [x1, z0], [x1, z1], [x0, z1]])


class Geometry:
    def __init__(self, summary):
        self.ballast = polygon(summary, "ballast_profile_xz_m")
        self.embankment = polygon(summary, "embankment_profile_xz_m")
        self.foundation = box(summary, "foundation_box_xz_m")
        self.sleeper = box(summary, "sleeper_box_xz_m")

    def substructure(self):
        return [p for p in (self.embankment, self.foundation) if p is not None]

    def outline(self, ax, sleeper=True, ballast=True):
        style = dict(fill=False, lw=0.9, ec="0.25", zorder=4)
        for p in self.substructure():
            ax.add_patch(Polygon(p, closed=True, **style))
        if ballast and self.ballast is not None:
            ax.add_patch(Polygon(self.ballast, closed=True, ls="--", **style))
        if sleeper and self.sleeper is not None:
            x0, z0 = self.sleeper[0]
            x1, z1 = self.sleeper[2]
            ax.add_patch(Rectangle((x0, z0), x1 - x0, z1 - z0, fc="0.82", ec="0.2", lw=0.9,
                                   zorder=3))


def interp(ts, key, t):
    if t is None or key not in ts or "time_s" not in ts or len(ts["time_s"]) == 0:
        return None
    ok = np.isfinite(ts[key]) & np.isfinite(ts["time_s"])
    if not ok.any():
        return None
    return float(np.interp(t, ts["time_s"][ok], ts[key][ok]))


# ---------------------------------------------------------------- frames by cycle

def pick_frames(fr, ts, summary, proxy):
    """The frames at the load minimum and maximum of the first and the last cycle.

    fr: [(number, path, time)]; proxy(path): a load measure where the time
    series has no load. Returns (rows, end, end_load): rows [(cycle, [(kind,
    frame, load)])] with kind "minimum" / "maximum" (load None where unknown),
    end the last frame (the one after the last cycle) and its load.
    """
    period = num(summary, "load_period_s") or 0.0
    timed = period > 0 and all(f[2] is not None for f in fr)
    loads = []
    for f in fr:
        L = interp(ts, "load_n", f[2])
        loads.append(L)
    if any(L is None for L in loads):
        loads = [proxy(f[1]) for f in fr]
        have_load = False
    else:
        have_load = True
    groups = {}
    if timed:
        ncyc = summary.get("cycles")
        ncyc = int(ncyc) if isinstance(ncyc, (int, float)) and ncyc > 0 else None
        if ncyc is None:
            ncyc = max(1, int(math.ceil(max(f[2] for f in fr) / period - 1e-6)))
        for i, f in enumerate(fr):
            k = int(math.floor(f[2] / period + 1e-6))
            if k < ncyc:
                groups.setdefault(k + 1, []).append(i)
    else:
        # The runner's schedule: a minimum and a maximum per cycle, then one more.
        for i in range(len(fr) // 2 * 2 if len(fr) > 2 else len(fr)):
            groups.setdefault(i // 2 + 1, []).append(i)
    rows = []
    if groups:
        keys = sorted(groups)
        for c in ([keys[0], keys[-1]] if keys[-1] != keys[0] else [keys[0]]):
            idx = groups[c]
            lo = min(idx, key=lambda i: loads[i])
            hi = max(idx, key=lambda i: loads[i])
            row = [("minimum", fr[lo], loads[lo] if have_load else None)]
            if hi != lo:
                row.append(("maximum", fr[hi], loads[hi] if have_load else None))
            rows.append((c, row))
    return rows, fr[-1], (interp(ts, "load_n", fr[-1][2]) if have_load else None)


def frame_caption(kind, cycle, frame, load, end=False):
    what = "end of the run" if end else f"cycle {cycle}, {kind} load"
    bits = []
    if frame[2] is not None:
        bits.append(f"t = {frame[2]:.3f} s")
    if load is not None:
        bits.append(f"F = {load / 1e3:.2f} kN")
    return what + (" (" + ", ".join(bits) + ")" if bits else "")


# ---------------------------------------------------------------- figures

def cycle_axis(ts, summary):
    period = num(summary, "load_period_s") or 0.0
    t = ts.get("time_s", np.zeros(0))
    if period > 0:
        return t / period, "load cycles [-]", period
    return t, "time [s]", 0.0


def fig_settlement(out, figs, ts, summary):
    cyc = read_csv(os.path.join(out, "cycles.csv"))
    x, xlabel, period = cycle_axis(ts, summary)
    ox = summary.get("observation_x_m")
    ox = ox if isinstance(ox, list) else []

    def xpos(i):
        try:
            return f"x = {float(ox[i]):.2f} m"
        except (IndexError, TypeError, ValueError):
            return None

    def per_cycle(k):  # cycles.csv, else the summary's per-cycle list
        if k in cyc:
            return cyc[k]
        v = summary.get(k)
        try:
            return np.asarray(v, dtype=float) if isinstance(v, list) and v else None
        except (TypeError, ValueError):
            return None

    def points(layer, offset):
        keys = []
        for k in set(ts) | set(cyc) | set(summary):
            m = re.fullmatch(layer + r"(\d+)_settlement_m", k)
            if m:
                keys.append((int(m.group(1)), k))
        res = []
        for n, k in sorted(set(keys)):
            res.append((xpos(offset + n - 1) or f"point {n}", ts.get(k), per_cycle(k)))
        if not res:  # older runs: the mean of the points
            per = summary.get(layer + "_settlement_m")
            per = np.asarray(per, dtype=float) if isinstance(per, list) and per else None
            if (layer + "_settlement_m") in ts or per is not None:
                res.append(("mean of the points", ts.get(layer + "_settlement_m"), per))
        return res

    sleeper_cycles = cyc.get("sleeper_settlement_m")
    if sleeper_cycles is None and isinstance(summary.get("sleeper_settlement_m"), list):
        sleeper_cycles = np.asarray(summary["sleeper_settlement_m"], dtype=float)
    panels = [
        ("(a) Sleeper", [("sleeper", ts.get("sleeper_settlement_m"), sleeper_cycles)]),
        ("(b) Embankment top", points("embankment", 0)),
        ("(c) Foundation top", points("foundation", 6)),
    ]
    if all(s is None and c is None for _, lines in panels for _, s, c in lines):
        return None
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.4))
    for ax, (title, lines) in zip(axes, panels):
        drawn = False
        n = len(lines)
        cmap = plt.get_cmap("viridis")
        sleeper = title.startswith("(a)")
        handles = []
        for i, (label, series, per) in enumerate(lines):
            col = "k" if sleeper else cmap(0.9 * i / max(n - 1, 1))
            mk = "o" if sleeper else "os^vDP"[i % 6]
            ls = "-" if sleeper else ("-", "--", "-.", ":")[i % 4]
            has_series = series is not None and len(series) == len(x) and len(x) > 0
            has_per = per is not None and len(per) > 0 and period > 0
            if has_series:
                ax.plot(x, 1e3 * series, color=col, lw=0.9 if sleeper else 1.0, ls=ls,
                        alpha=0.35 if sleeper else 0.8,
                        label="time series" if sleeper else (None if has_per else label))
                drawn = True
            if has_per:
                cn = cyc.get("cycle")
                cn = cn if cn is not None and len(cn) == len(per) else np.arange(1, len(per) + 1)
                cy, sv = np.asarray(cn, dtype=float), 1e3 * np.asarray(per, dtype=float)
                if len(cy) and cy[0] > 0 and (sleeper or not has_series):  # zero at the start
                    cy, sv = np.concatenate([[0.0], cy]), np.concatenate([[0.0], sv])
                ax.plot(cy, sv, marker=mk, ls="-" if sleeper else "none", color=col,
                        ms=5 if sleeper else 5.5, mfc=col if sleeper else "white", mew=1.3,
                        lw=1.2, label="end of cycle" if sleeper else label,
                        zorder=5)
                if not has_series and not sleeper:
                    ax.plot(cy, sv, ls=ls, color=col, lw=1.0)
                drawn = True
            if not sleeper and (has_series or has_per):
                handles.append(Line2D([], [], color=col, ls=ls, lw=1.0,
                                      marker=mk if has_per else None, ms=5.5, mfc="white",
                                      mew=1.3, label=label))
        if not drawn:
            ax.text(0.5, 0.5, "no data in this run", ha="center", va="center",
                    transform=ax.transAxes, color="0.4")
        ax.set_title(title)
        ax.set_xlabel(xlabel)
        ax.set_ylabel("settlement [mm]")
        if period > 0:
            ax.xaxis.set_major_locator(MaxNLocator(integer=True))
        ax.grid(alpha=0.3)
        if drawn:
            ax.legend(handles=None if sleeper else handles, loc="best", ncol=2 if n > 3 else 1,
                      frameon=True, framealpha=0.85,
                      title=None if sleeper else "markers: end of cycle",
                      title_fontsize=8.5)
    fig.suptitle("Settlement (positive downwards, zero at the end of the sleeper's seating)",
                 fontsize=10.5)
    fig.tight_layout()
    fig.savefig(os.path.join(figs, "settlement.png"), dpi=DPI)
    plt.close(fig)
    return "settlement.png"


def fig_load(out, figs, ts, summary):
    t = ts["time_s"]
    period = num(summary, "load_period_s") or 0.0
    fig, ax = plt.subplots(figsize=(8, 3.6))
    ax.plot(t, ts["load_n"] / 1e3, color="tab:red", lw=1.1, label="load on the sleeper")
    if period > 0 and len(t):
        for k in range(1, int(math.floor(np.nanmax(t) / period + 1e-6)) + 1):
            ax.axvline(k * period, color="0.6", lw=0.7, ls=":")
    ft = sorted(set(read_pvd(os.path.join(out, "force_chains.pvd")).values())
                | set(read_pvd(os.path.join(out, "substructure.pvd")).values()))
    if ft and len(t):
        ax.plot(ft, [interp(ts, "load_n", u) / 1e3 for u in ft], "o", ms=4, mfc="none",
                color="k", label="output frames")
        ax.legend(loc="best")
    ax.set_xlabel("time [s]" + (" (dotted: cycle ends)" if period > 0 else ""))
    ax.set_ylabel("sleeper load [kN]")
    ax.grid(alpha=0.3)
    ax.set_title("Load history")
    fig.tight_layout()
    fig.savefig(os.path.join(figs, "load.png"), dpi=DPI)
    plt.close(fig)
    return "load.png"


def chain_data(path):
    d = read_csv(path)
    if not all(k in d for k in ("xa", "za", "xb", "zb", "force_n")):
        return None
    seg = np.stack([d["xa"], d["za"], d["xb"], d["zb"]], axis=1).reshape(-1, 2, 2)
    f = d["force_n"]
    ok = np.all(np.isfinite(seg.reshape(-1, 4)), axis=1) & np.isfinite(f)
    return seg[ok], f[ok]


def fig_force_chains(out, figs, ts, summary, geo):
    fr = frames(out, "chains", "force_chains.pvd")
    if not fr:
        return None
    cache = {}

    def data(path):
        if path not in cache:
            cache[path] = chain_data(path)
        return cache[path]

    def total(path):
        d = data(path)
        return float(np.sum(d[1])) if d is not None else 0.0

    rows, _, _ = pick_frames(fr, ts, summary, total)
    rows = [(c, [p for p in row if data(p[1][1]) is not None]) for c, row in rows]
    rows = [(c, row) for c, row in rows if row]
    if not rows:
        return None
    sel = [data(p[1][1]) for _, row in rows for p in row]
    if not any(len(f) for _, f in sel):
        return None  # no contact above the output threshold in any frame
    fmax = max((float(np.max(f)) for _, f in sel if len(f)), default=1.0) or 1.0
    # The view: the ballast with the sleeper on it and the top of the embankment.
    pts = [s.reshape(-1, 2) for s, _ in sel if len(s)]
    for p in (geo.ballast, geo.sleeper):
        if p is not None:
            pts.append(p)
    pts = np.concatenate(pts) if pts else np.array([[0.0, 0.0], [1.0, 1.0]])
    x0, z0 = pts.min(axis=0)
    x1, z1 = pts.max(axis=0)
    pad = 0.03 * (x1 - x0)
    zlo = z0 - max(0.25 * (z1 - z0), pad) if geo.embankment is not None else z0 - pad
    xlim, zlim = (x0 - pad, x1 + pad), (zlo, z1 + pad)
    aspect = (zlim[1] - zlim[0]) / (xlim[1] - xlim[0])
    ncol = max(len(row) for _, row in rows)
    nrow = len(rows)
    pw = 6.6 if ncol > 1 else 9.0
    fig, axes = plt.subplots(nrow, ncol, figsize=(pw * ncol + 1.2, (pw * aspect + 0.9) * nrow),
                             squeeze=False)
    cmap = plt.get_cmap("turbo")
    norm = mcolors.Normalize(0.0, fmax)
    for r, (cycle, row) in enumerate(rows):
        for c in range(ncol):
            ax = axes[r, c]
            if c >= len(row):
                ax.set_visible(False)
                continue
            kind, frame, load = row[c]
            seg, f = data(frame[1])
            order = np.argsort(f)  # the strongest chains on top
            seg, f = seg[order], f[order]
            lc = LineCollection(seg, linewidths=0.25 + 3.0 * f / fmax, colors=cmap(norm(f)),
                                capstyle="round", zorder=2)
            ax.add_collection(lc)
            geo.outline(ax)
            if geo.sleeper is not None:
                (sx0, sz0), (sx1, sz1) = geo.sleeper[0], geo.sleeper[2]
                ax.text(0.5 * (sx0 + sx1), 0.5 * (sz0 + sz1), "sleeper", ha="center",
                        va="center", color="0.35", fontsize=9, zorder=5)
            ax.set_xlim(*xlim)
            ax.set_ylim(*zlim)
            ax.set_aspect("equal")
            ax.set_xlabel("x [m]")
            ax.set_ylabel("z [m]")
            ax.set_title(frame_caption(kind, cycle, frame, load) + f", {len(f)} contacts")
    sm = plt.cm.ScalarMappable(norm=norm, cmap=cmap)
    fig.tight_layout(rect=(0, 0, 0.92, 0.96))
    cax = fig.add_axes((0.935, 0.12, 0.013, 0.76))
    fig.colorbar(sm, cax=cax, label="normal contact force [N]")
    fig.suptitle("Force chains, side view (line width and colour by the normal force)",
                 fontsize=10.5)
    fig.savefig(os.path.join(figs, "force_chains.png"), dpi=DPI)
    plt.close(fig)
    return "force_chains.png"


def sub_data(path):
    d = read_csv(path)
    if "x" not in d or "z" not in d or len(d["x"]) < 3:
        return None
    # One value per (x, z): the band may hold several Gauss points there.
    key = np.round(np.stack([d["x"], d["z"]], axis=1), 6)
    ok = np.all(np.isfinite(key), axis=1)
    key = key[ok]
    uniq, inv = np.unique(key, axis=0, return_inverse=True)
    inv = inv.reshape(-1)
    res = {"x": uniq[:, 0], "z": uniq[:, 1]}
    cnt = np.bincount(inv, minlength=len(uniq))
    for k in ("szz_change_pa", "eq_plastic_strain", "szz_pa"):
        if k in d:
            v = d[k][ok]
            fin = np.isfinite(v)
            s = np.bincount(inv[fin], weights=v[fin], minlength=len(uniq))
            c = np.bincount(inv[fin], minlength=len(uniq))
            res[k] = np.where(c > 0, s / np.maximum(c, 1), np.nan)
    res["count"] = cnt
    return res


def colorbar_axes(ax):
    """An axes for a colour bar right of ax, as high as ax is drawn (equal aspect)."""
    try:
        from mpl_toolkits.axes_grid1 import make_axes_locatable
        return make_axes_locatable(ax).append_axes("right", size="2.5%", pad=0.1)
    except ImportError:
        from matplotlib.colorbar import make_axes
        return make_axes(ax, fraction=0.035, pad=0.02)[0]


def triangulation(x, z, geo):
    tri = mtri.Triangulation(x, z)
    t = tri.triangles
    cx = x[t].mean(axis=1)
    cz = z[t].mean(axis=1)
    # Drop the triangles with an edge much longer than the local point spacing
    # (the spacing of each vertex to its nearest neighbour): the slivers along
    # a straight mesh edge, e.g. a half section's symmetry plane, where the
    # outermost Gauss-point columns of two layers join points metres apart.
    nn = np.full(len(x), np.inf)
    e = tri.edges
    le = np.hypot(x[e[:, 0]] - x[e[:, 1]], z[e[:, 0]] - z[e[:, 1]])
    np.minimum.at(nn, e[:, 0], le)
    np.minimum.at(nn, e[:, 1], le)
    edge = np.stack([np.hypot(x[t[:, i]] - x[t[:, (i + 1) % 3]], z[t[:, i]] - z[t[:, (i + 1) % 3]])
                     for i in range(3)], axis=1)
    mask = edge.max(axis=1) > 3.0 * nn[t].max(axis=1)
    parts = geo.substructure()
    if parts:
        inside = np.zeros(len(t), dtype=bool)
        for p in parts:
            inside |= Path(p).contains_points(np.stack([cx, cz], axis=1))
        mask |= ~inside
    if mask.all():
        mask[:] = False
    tri.set_mask(mask)
    return tri


def fig_substructure(out, figs, ts, summary, geo):
    fr = frames(out, "substructure", "substructure.pvd")
    if not fr:
        return None
    cache = {}

    def data(path):
        if path not in cache:
            cache[path] = sub_data(path)
        return cache[path]

    def proxy(path):  # the most compressed frame has the largest load
        d = data(path)
        v = d.get("szz_change_pa") if d else None
        return -float(np.nansum(v)) if v is not None else 0.0

    rows, end, end_load = pick_frames(fr, ts, summary, proxy)
    shown = []
    if rows:
        c, row = rows[-1]
        mx = [p for p in row if p[0] == "maximum"]
        if mx and mx[0][1][0] != end[0]:
            shown.append((frame_caption("maximum", c, mx[0][1], mx[0][2]), mx[0][1]))
    shown.append((frame_caption(None, None, end, end_load, end=True), end))
    shown = [(cap, f) for cap, f in shown if data(f[1]) is not None]
    if not shown:
        return None
    fields = [("szz_change_pa", 1e-3, ("vertical stress change", "kPa"),
               "vertical stress change Δσ$_{zz}$ since seating"),
              ("eq_plastic_strain", 1.0, ("equivalent plastic strain", "-"),
               "accumulated equivalent plastic strain")]
    fields = [f for f in fields if any(f[0] in data(fp[1]) for _, fp in shown)]
    if not fields:
        return None
    allpts = [np.stack([data(f[1])["x"], data(f[1])["z"]], axis=1) for _, f in shown]
    allpts += geo.substructure()
    allpts = np.concatenate(allpts)
    x0, z0 = allpts.min(axis=0)
    x1, z1 = allpts.max(axis=0)
    pad = 0.02 * (x1 - x0)
    aspect = (z1 - z0 + 2 * pad) / (x1 - x0 + 2 * pad)
    ncol = len(fields)
    pw = 6.4
    fig, axes = plt.subplots(len(shown), ncol, figsize=(pw * ncol + 1.6 * ncol,
                                                       (pw * aspect + 1.15) * len(shown) + 0.4),
                             squeeze=False)
    clip = None
    parts = geo.substructure()
    if parts:
        clip = Path.make_compound_path(*[Path(np.vstack([p, p[:1]]), closed=True) for p in parts])
    panel = iter("abcdefgh")
    for r, (cap, fr_) in enumerate(shown):
        d = data(fr_[1])
        tri = triangulation(d["x"], d["z"], geo)
        for c, (key, scale, (name, unit), what) in enumerate(fields):
            ax = axes[r, c]
            ax.set_title(f"({next(panel)}) {what}\n{cap}")
            if key not in d or not np.isfinite(d[key]).any():
                ax.text(0.5, 0.5, "not in this frame", ha="center", va="center",
                        transform=ax.transAxes, color="0.4")
            else:
                v = np.nan_to_num(d[key] * scale, nan=0.0)
                lo, hi = float(v.min()), float(v.max())
                if key == "eq_plastic_strain":
                    lo = min(lo, 0.0)
                big = max(abs(lo), abs(hi))
                if hi - lo <= 1e-9 * max(big, 1e-300):
                    # A uniform field (e.g. no plastic strain yet): one grey band, no scale.
                    eps = max(1e-6 * big, 1e-300)
                    cs = ax.tricontourf(tri, v, levels=[lo - eps, hi + eps], colors=["0.93"])
                    what_unit = "" if unit == "-" else " " + unit
                    ax.text(0.5, 0.5, f"uniform: {lo:.3g}{what_unit}", ha="center",
                            va="center", transform=ax.transAxes, color="0.3", zorder=6)
                    cb = None
                else:
                    levels = MaxNLocator(14).tick_values(lo, hi)
                    ticks = None
                    extend = "neither"
                    if key == "eq_plastic_strain":
                        # zero (elastic) shows white, below the first band
                        cmap, norm = plt.get_cmap("hot_r").copy(), None
                        cmap.set_under("white")
                        ticks = MaxNLocator(7).tick_values(0.0, hi)
                        ticks = ticks[(ticks > 0) & (ticks <= hi * (1 + 1e-9))]
                        levels = levels.copy()
                        levels[0] = max(1e-3 * hi, np.nextafter(0.0, 1.0))
                        extend = "min"
                    elif lo < 0.0 < hi:
                        m = max(-lo, hi)
                        cmap, norm = plt.get_cmap("RdBu_r"), mcolors.TwoSlopeNorm(0.0, -m, m)
                    elif hi <= 0.0:
                        cmap, norm = plt.get_cmap("Blues_r"), None
                    else:
                        cmap, norm = plt.get_cmap("Reds"), None
                    cs = ax.tricontourf(tri, v, levels=levels, cmap=cmap, norm=norm,
                                        extend=extend)
                    cb = fig.colorbar(cs, cax=colorbar_axes(ax), ticks=ticks)
                if clip is not None:
                    patch = PathPatch(clip, transform=ax.transData, fc="none", ec="none")
                    for coll in cs.collections:
                        coll.set_clip_path(patch)
                if cb is not None:
                    e = int(math.floor(math.log10(big))) if big > 0 else 0
                    if e < -2 or e > 3:  # the power of ten in the label, not over the bar
                        cb.formatter = FuncFormatter(lambda u, _, e=e: f"{u / 10 ** e:g}")
                        cb.update_ticks()
                        unit = f"$10^{{{e}}}$" + ("" if unit == "-" else " " + unit)
                    cb.set_label(f"{name} [{unit}]")
            geo.outline(ax, sleeper=False, ballast=False)
            ax.set_xlim(x0 - pad, x1 + pad)
            ax.set_ylim(z0 - pad, z1 + pad)
            ax.set_aspect("equal")
            ax.set_xlabel("x [m]")
            ax.set_ylabel("z [m]")
    fig.suptitle("Substructure, mid-slice section (fields from the Gauss points; stress: "
                 "tension positive)", fontsize=10.5)
    fig.tight_layout(rect=(0, 0, 1, 0.97), h_pad=1.5)
    fig.savefig(os.path.join(figs, "substructure.png"), dpi=DPI)
    plt.close(fig)
    return "substructure.png"


def fig_energy(out, figs, ts, summary):
    t = ts["time_s"]
    fig, ax = plt.subplots(figsize=(7, 4))
    for k in ("kinetic_energy_j", "elastic_energy_j", "dissipated_energy_j", "energy_balance_j"):
        if k in ts:
            ax.plot(t, ts[k], label=k[:-2].replace("_", " "))
    ax.set_xlabel("time [s]")
    ax.set_ylabel("energy [J]")
    ax.grid(alpha=0.3)
    ax.legend()
    ax.set_title("DEM energies")
    fig.tight_layout()
    fig.savefig(os.path.join(figs, "energy.png"), dpi=DPI)
    plt.close(fig)
    return "energy.png"


def decorate(ax, xlabel, ylabel, title, legend=True):
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(alpha=0.3)
    if legend:
        ax.legend(loc="best")


def fig_section(out, figs, ts, summary):
    n = 0
    while f"rail_seat{n + 1}_force_n" in ts:
        n += 1
    if n == 0:
        return None
    t = ts["time_s"]
    shares = summary.get("rail_seat_peak_share") or []
    beam = num(summary, "extension_distribution_factor")
    cmap = plt.get_cmap("viridis")
    colour = [cmap(0.9 * k / max(1, n - 1)) for k in range(n)]
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2))
    ax = axes[0]
    wheel = None  # the wheel load the shares are of: a peak over its share
    for k in range(n):
        f = ts[f"rail_seat{k + 1}_force_n"]
        label = f"sleeper {k + 1}"
        if k < len(shares) and shares[k]:
            label += f": peak {shares[k]:.3f} of a wheel"
            if wheel is None and len(f):
                wheel = np.nanmax(f) / shares[k]
        ax.plot(t, f / 1e3, color=colour[k], lw=1.0, label=label)
    if beam and wheel:
        ax.axhline(beam * wheel / 1e3, color="k", ls="--", lw=0.8,
                   label=f"beam on the measured track: {beam:.3f}")
    decorate(ax, "time [s]", "rail-seat force [kN]", "(a) Rail-seat forces")
    ax = axes[1]
    for k in range(n):
        key = f"sleeper{k + 1}_settlement_m"
        if key in ts:
            ax.plot(t, ts[key] * 1e3, color=colour[k], lw=1.0, label=f"sleeper {k + 1}")
    decorate(ax, "time [s]", "settlement [mm] (positive down)", "(b) Sleeper settlements")
    ax = axes[2]
    rails = frames(out, "rail", "force_chains.pvd")
    for i, (num_, path, time) in enumerate(rails):
        r = read_csv(path)
        if "x_m" not in r or "deflection_m" not in r:
            continue
        lab = f"frame {num_}" + (f", t = {time:.3f} s" if time is not None else "")
        ax.plot(r["x_m"], r["deflection_m"] * 1e3, lw=1.0,
                color=plt.get_cmap("plasma")(0.85 * i / max(1, len(rails) - 1)), label=lab)
    decorate(ax, "position along the rail [m]", "deflection [mm] (positive down)",
             "(c) Rail deflection line", legend=bool(rails))
    fig.suptitle("Track section: the load each sleeper carries is a result")
    fig.tight_layout()
    fig.savefig(os.path.join(figs, "section.png"), dpi=DPI)
    plt.close(fig)
    return "section.png"


def main(out):
    figs = os.path.join(out, "figures")
    os.makedirs(figs, exist_ok=True)
    ts = read_csv(os.path.join(out, "timeseries.csv"))
    if "time_s" not in ts:
        sys.exit(f"plot_results.py: no time_s column in {os.path.join(out, 'timeseries.csv')}")
    summary = read_summary(out)
    geo = Geometry(summary)
    jobs = []
    if "load_n" in ts:
        jobs.append(lambda: fig_settlement(out, figs, ts, summary))
        jobs.append(lambda: fig_load(out, figs, ts, summary))
    jobs.append(lambda: fig_force_chains(out, figs, ts, summary, geo))
    jobs.append(lambda: fig_substructure(out, figs, ts, summary, geo))
    if "rail_seat1_force_n" in ts:
        jobs.append(lambda: fig_section(out, figs, ts, summary))
    if "kinetic_energy_j" in ts and "load_n" not in ts:
        jobs.append(lambda: fig_energy(out, figs, ts, summary))
    failed = 0
    for job in jobs:
        try:
            w = job()
        except Exception:  # one figure's failure does not cost the others
            traceback.print_exc()
            plt.close("all")
            failed += 1
            continue
        if w:
            print(os.path.join(figs, w))
    return 1 if failed else 0


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit("usage: plot_results.py OUT_DIR")
    sys.exit(main(sys.argv[1]))
