#!/usr/bin/python3
"""Figures of a trackbed run (issue 7 item 7), with Debian's matplotlib.

Usage: /usr/bin/python3 tools/plot_results.py OUT_DIR

Reads OUT_DIR/timeseries.csv, summary.json and, for the track model, the
side-view frames chains_NNNNNN.csv and substructure_NNNNNN.csv; writes PNGs to
OUT_DIR/figures/:
  settlement.png    sleeper, embankment-top and foundation-top settlement vs cycles
  load.png          the load history on the sleeper
  force_chains.png  force chains (side view) at the minimum and maximum load, width by force
  substructure.png  vertical stress change and equivalent plastic strain in the substructure
  energy.png        DEM energies (DEM-only runs)
"""
import csv
import glob
import json
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.collections import LineCollection  # noqa: E402


def read_csv(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    header, data = rows[0], rows[1:]
    cols = {h: [] for h in header}
    for r in data:
        for h, v in zip(header, r):
            cols[h].append(float(v))
    return cols


def main(out):
    figs = os.path.join(out, "figures")
    os.makedirs(figs, exist_ok=True)
    ts = read_csv(os.path.join(out, "timeseries.csv"))
    summary = {}
    if os.path.exists(os.path.join(out, "summary.json")):
        with open(os.path.join(out, "summary.json")) as f:
            summary = json.load(f)
    t = ts["time_s"]
    written = []

    if "load_n" in ts:
        period = summary.get("load_period_s") or 0.0
        cyc = [x / period for x in t] if period > 0 else t
        xlabel = "load cycles" if period > 0 else "time [s]"
        fig, ax = plt.subplots(figsize=(7, 4))
        ax.plot(cyc, [1e3 * v for v in ts["sleeper_settlement_m"]], label="sleeper", color="k")
        emb = [k for k in ts if k.startswith("embankment") and k.endswith("_settlement_m")]
        fdn = [k for k in ts if k.startswith("foundation") and k.endswith("_settlement_m")]
        for keys, name, col in ((emb, "embankment top (mean of 6 points)", "tab:orange"),
                                (fdn, "foundation top (mean of 6 points)", "tab:blue")):
            if keys:
                mean = [sum(ts[k][i] for k in keys) / len(keys) for i in range(len(t))]
                ax.plot(cyc, [1e3 * v for v in mean], label=name, color=col)
        per = summary.get("sleeper_settlement_m", [])
        if per and period > 0:
            ax.plot(range(1, len(per) + 1), [1e3 * v for v in per], "ko", label="sleeper, end of cycle")
        ax.set_xlabel(xlabel)
        ax.set_ylabel("settlement [mm]")
        ax.grid(alpha=0.3)
        ax.legend()
        ax.set_title("Settlement")
        fig.tight_layout()
        fig.savefig(os.path.join(figs, "settlement.png"), dpi=120)
        plt.close(fig)
        written.append("settlement.png")

        fig, ax = plt.subplots(figsize=(7, 3.5))
        ax.plot(t, [v / 1e3 for v in ts["load_n"]], color="tab:red")
        ax.set_xlabel("time [s]")
        ax.set_ylabel("sleeper load [kN]")
        ax.grid(alpha=0.3)
        ax.set_title("Load history")
        fig.tight_layout()
        fig.savefig(os.path.join(figs, "load.png"), dpi=120)
        plt.close(fig)
        written.append("load.png")

    chains = sorted(glob.glob(os.path.join(out, "chains_*.csv")))
    if chains:
        # Frames come at the load minimum and maximum of each cycle: take the
        # last pair and tell them apart by their total contact force.
        pair = chains[-2:] if len(chains) >= 2 else chains
        data = [read_csv(p) for p in pair]
        data.sort(key=lambda d: sum(d["force_n"]))
        # Panel height from the layer's aspect ratio (a ballast layer is ~7x
        # wider than high), so that the equal-aspect plots fill the figure.
        xs = [v for d in data for v in d["xa"] + d["xb"]] or [0.0, 1.0]
        zs = [v for d in data for v in d["za"] + d["zb"]] or [0.0, 1.0]
        aspect = (max(zs) - min(zs)) / max(max(xs) - min(xs), 1e-9)
        panel = min(max(9.0 * aspect, 1.0), 6.0) + 1.5
        fig, axes = plt.subplots(len(data), 1, figsize=(10, panel * len(data)), squeeze=False)
        fmax = max(max(d["force_n"], default=1.0) for d in data) or 1.0
        for ax, d, title in zip(axes[:, 0], data, ("minimum load", "maximum load")):
            segs = [((xa, za), (xb, zb)) for xa, za, xb, zb in zip(d["xa"], d["za"], d["xb"], d["zb"])]
            widths = [0.2 + 3.0 * f / fmax for f in d["force_n"]]
            ax.add_collection(LineCollection(segs, linewidths=widths, colors="k"))
            pad = 0.02 * (max(xs) - min(xs))
            ax.set_xlim(min(xs) - pad, max(xs) + pad)  # the same frame in both panels
            ax.set_ylim(min(zs) - pad, max(zs) + pad)
            ax.set_aspect("equal")
            ax.set_xlabel("x [m]")
            ax.set_ylabel("z [m]")
            ax.set_title(f"Force chains at {title} (line width by normal force, max {fmax:.0f} N)")
        fig.tight_layout()
        fig.savefig(os.path.join(figs, "force_chains.png"), dpi=120)
        plt.close(fig)
        written.append("force_chains.png")

    subs = sorted(glob.glob(os.path.join(out, "substructure_*.csv")))
    if subs:
        data = [read_csv(p) for p in subs[-2:]]
        d = max(data, key=lambda d: -sum(d["szz_change_pa"]))  # the most compressed (max load)
        fig, axes = plt.subplots(2, 1, figsize=(8, 6.5))
        sc = axes[0].scatter(d["x"], d["z"], c=[v / 1e3 for v in d["szz_change_pa"]], s=8, cmap="viridis")
        fig.colorbar(sc, ax=axes[0], label="vertical stress change [kPa]")
        axes[0].set_title("Vertical stress from the traffic load (geostatic part removed), max load")
        sc = axes[1].scatter(d["x"], d["z"], c=d["eq_plastic_strain"], s=8, cmap="magma")
        fig.colorbar(sc, ax=axes[1], label="equivalent plastic strain [-]")
        axes[1].set_title("Accumulated plastic strain")
        for ax in axes:
            ax.set_aspect("equal")
            ax.set_xlabel("x [m]")
            ax.set_ylabel("z [m]")
        fig.tight_layout()
        fig.savefig(os.path.join(figs, "substructure.png"), dpi=120)
        plt.close(fig)
        written.append("substructure.png")

    if "kinetic_energy_j" in ts and "load_n" not in ts:
        fig, ax = plt.subplots(figsize=(7, 4))
        for k in ("kinetic_energy_j", "elastic_energy_j", "dissipated_energy_j", "energy_balance_j"):
            if k in ts:
                ax.plot(t, ts[k], label=k.replace("_j", " [J]").replace("_", " "))
        ax.set_xlabel("time [s]")
        ax.set_ylabel("energy [J]")
        ax.grid(alpha=0.3)
        ax.legend()
        fig.tight_layout()
        fig.savefig(os.path.join(figs, "energy.png"), dpi=120)
        plt.close(fig)
        written.append("energy.png")

    for w in written:
        print(os.path.join(figs, w))


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit("usage: plot_results.py OUT_DIR")
    main(sys.argv[1])
