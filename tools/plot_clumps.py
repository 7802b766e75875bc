#!/usr/bin/python3
"""Pictures of trackbed ballast clumps (run with Debian's /usr/bin/python3 + python3-matplotlib).

  /usr/bin/python3 tools/plot_clumps.py gallery clump_library.txt docs/clump_gallery.png
  /usr/bin/python3 tools/plot_clumps.py slice slice_spheres.txt docs/ballast_slice.png [note]

gallery: reads the template library text format (trackbed-clump-library 1) and
draws each stone's spheres inside its polyhedron (wireframe).
slice: reads lines "x y z r clump" of a packed layer and draws the section
y = mid-width (circles where the plane cuts the spheres), coloured by clump,
with the reference trapezoid outline; the optional note (e.g. the stone's E)
is added to the title.
"""
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import PatchCollection  # noqa: E402
from matplotlib.patches import Circle  # noqa: E402


def read_library(path):
    shapes = []
    with open(path) as f:
        words = [line.split() for line in f if line.strip() and not line.startswith("#")]
    assert words[0][0] == "trackbed-clump-library", "not a clump library"
    i = 2
    while i < len(words):
        w = words[i]
        if w[0] == "shape":
            shape = {"sieve": float(w[2]), "dims": [float(x) for x in w[8:11]], "s": [], "v": [],
                     "f": []}
            shapes.append(shape)
        elif w[0] == "s":
            shape["s"].append([float(x) for x in w[1:5]])
        elif w[0] == "v":
            shape["v"].append([float(x) for x in w[1:4]])
        elif w[0] == "f":
            shape["f"].append([int(x) for x in w[2:]])
        elif w[0] == "quality":
            shape["ratio"] = float(w[1])
        i += 1
    return shapes


def gallery(lib_path, out):
    shapes = read_library(lib_path)[:12]
    fig = plt.figure(figsize=(12, 9))
    u, v = np.mgrid[0:2 * np.pi:16j, 0:np.pi:10j]
    for k, s in enumerate(shapes):
        ax = fig.add_subplot(3, 4, k + 1, projection="3d")
        verts = np.array(s["v"]) * 1e3
        for face in s["f"]:
            loop = verts[face + [face[0]]]
            ax.plot(loop[:, 0], loop[:, 1], loop[:, 2], color="0.3", lw=0.5)
        for x, y, z, r in s["s"]:
            r *= 1e3
            ax.plot_surface(x * 1e3 + r * np.cos(u) * np.sin(v), y * 1e3 + r * np.sin(u) * np.sin(v),
                            z * 1e3 + r * np.cos(v), color="tab:orange", alpha=0.55, linewidth=0)
        lim = 0.55 * max(s["dims"]) * 1e3
        ax.set_xlim(-lim, lim)
        ax.set_ylim(-lim, lim)
        ax.set_zlim(-lim, lim)
        ax.set_box_aspect((1, 1, 1))
        ax.set_title(f"sieve {1e3 * s['sieve']:.1f} mm, n={len(s['s'])}, V/Vp={s['ratio']:.2f}",
                     fontsize=8)
        ax.tick_params(labelsize=5)
    fig.suptitle("trackbed: ballast stones = spheres grown inside random convex polyhedra "
                 "(EN 13450 31.5/50, axes in mm)")
    fig.tight_layout()
    fig.savefig(out, dpi=110)


def slice_plot(path, out, note=""):
    d = np.loadtxt(path)
    x, y, z, r, c = d[:, 0], d[:, 1], d[:, 2], d[:, 3], d[:, 4].astype(int)
    ymid = 0.5 * (y.min() + y.max())
    cut = np.abs(y - ymid) < r
    rc = np.sqrt(r[cut] ** 2 - (y[cut] - ymid) ** 2)
    fig, axes = plt.subplots(2, 1, figsize=(13, 6.5), gridspec_kw={"height_ratios": [1, 1]})
    rng = np.random.default_rng(1)
    colours = rng.random((c.max() + 1, 3)) * 0.6 + 0.3
    for ax, (x0, x1) in zip(axes, [(-0.05, 2.05), (0.0, 0.6)]):
        patches = [Circle((xi, zi), ri) for xi, zi, ri in zip(x[cut], z[cut], rc)]
        pc = PatchCollection(patches, facecolors=colours[c[cut]], edgecolors="0.2", linewidths=0.2)
        ax.add_collection(pc)
        ax.plot([0, 2.0, 1.75, 0.25, 0], [0, 0, 0.3, 0.3, 0], "k--", lw=1,
                label="reference trapezoid (DESIGN.md §6)")
        ax.axhline(0, color="k", lw=1.5)
        ax.set_xlim(x0, x1)
        ax.set_ylim(-0.02, 0.36)
        ax.set_aspect("equal")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("z [m]")
    axes[0].legend(loc="upper right", fontsize=8)
    n_clumps = len(np.unique(c))
    axes[0].set_title(f"settled ballast slice: {n_clumps} clumps, {len(x)} spheres; section at "
                      f"y = {ymid:.3f} m (bottom: detail of the left shoulder)"
                      + (f"\n{note}" if note else ""))
    fig.tight_layout()
    fig.savefig(out, dpi=110)


if __name__ == "__main__":
    if len(sys.argv) not in (4, 5) or sys.argv[1] not in ("gallery", "slice"):
        sys.exit(__doc__)
    if sys.argv[1] == "gallery":
        gallery(sys.argv[2], sys.argv[3])
    else:
        slice_plot(*sys.argv[2:])
