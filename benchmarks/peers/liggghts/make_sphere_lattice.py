#!/usr/bin/python3
"""Writes the LIGGGHTS data file of the dense-pack sphere benchmark (issue 3).

9,984 spheres of radius 0.0175 m (density 2545 kg/m^3) on a jittered simple-cubic
lattice of 6 x 52 x 32 sites, pitch 0.037 m, centred in x and y in the
0.23 m x 2.0 m box, first layer 1 mm above the floor; each centre is displaced by a
uniform random jitter of +-0.5 mm per axis (lattice gap 2 mm, so no initial
overlap) and each sphere gets a uniform random velocity of +-0.01 m/s per axis
(the set-up of bench_granular's BM_DensePackSpheres).
Deterministic for a given --seed.

Usage: make_sphere_lattice.py OUT.data [--seed N] [--jitter M] [--speed V] [--nz K]
"""
import argparse
import random

p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
p.add_argument("out")
p.add_argument("--seed", type=int, default=20261213)
p.add_argument("--jitter", type=float, default=0.0005, help="m, per axis, uniform +-")
p.add_argument("--speed", type=float, default=0.01, help="m/s, per axis, uniform +-")
p.add_argument("--nz", type=int, default=32, help="lattice layers (32 for the benchmark)")
p.add_argument("--zhi", type=float, default=1.4, help="box top, m (open: no wall there)")
a = p.parse_args()

nx, ny, nz = 6, 52, a.nz
pitch, radius, density = 0.037, 0.0175, 2545.0
lx, ly = 0.23, 2.0
x0 = 0.5 * (lx - (nx - 1) * pitch)
y0 = 0.5 * (ly - (ny - 1) * pitch)
z0 = radius + 0.001
if z0 + (nz - 1) * pitch + radius + a.jitter >= a.zhi:
    raise SystemExit(f"make_sphere_lattice: --zhi {a.zhi} m is below the top layer; raise it")

rng = random.Random(a.seed)
atoms, vels = [], []
n = 0
for k in range(nz):
    for j in range(ny):
        for i in range(nx):
            n += 1
            x = x0 + i * pitch + rng.uniform(-a.jitter, a.jitter)
            y = y0 + j * pitch + rng.uniform(-a.jitter, a.jitter)
            z = z0 + k * pitch + rng.uniform(-a.jitter, a.jitter)
            v = [rng.uniform(-a.speed, a.speed) for _ in range(3)]
            atoms.append(f"{n} 1 {2 * radius:.6f} {density:.1f} {x:.9f} {y:.9f} {z:.9f}")
            vels.append(f"{n} {v[0]:.9f} {v[1]:.9f} {v[2]:.9f} 0 0 0")

with open(a.out, "w") as f:
    f.write("trackbed dense-pack spheres (issue 3): jittered simple-cubic lattice\n\n")
    f.write(f"{n} atoms\n1 atom types\n\n")
    f.write(f"0 {lx} xlo xhi\n0 {ly} ylo yhi\n0 {a.zhi} zlo zhi\n\n")
    f.write("Atoms\n\n" + "\n".join(atoms) + "\n\nVelocities\n\n" + "\n".join(vels) + "\n")
print(f"make_sphere_lattice: wrote {n} spheres to {a.out}")
