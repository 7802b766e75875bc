#!/usr/bin/python3
"""Porosity of a box of the bed, by Monte Carlo over the union of its spheres.

Usage: /usr/bin/python3 tools/bed_porosity.py PARTICLES.vtp x0 x1 z0 z1 y0 y1
(box bounds in m; 100,000 points, seed 1: the standard error of the solid
fraction is ~0.0015). Reads the raw appended Points and radius arrays that
trackbed's particles_*.vtp carry. Needs numpy and scipy (Debian's
python3-numpy, python3-scipy).
"""
import sys, struct, re, numpy as np
def read_vtp(p):
    b = open(p,'rb').read()
    head, data = b.split(b'<AppendedData encoding="raw">')
    data = data[data.index(b'_')+1:]
    n = int(re.search(rb'NumberOfPoints="(\d+)"', head).group(1))
    def arr(name, comps, dt):
        off = int(re.search(rb'Name="%s"[^>]*offset="(\d+)"' % name.encode(), head).group(1))
        nbytes = struct.unpack('<Q', data[off:off+8])[0]
        a = np.frombuffer(data[off+8:off+8+nbytes], dtype=dt)
        return a.reshape(n, comps) if comps > 1 else a
    return arr('Points', 3, '<f8'), arr('radius', 1, '<f8')
def solid_fraction(x, r, box, samples=100000, seed=1):
    rng = np.random.default_rng(seed)
    lo, hi = np.array(box[0]), np.array(box[1])
    p = lo + (hi - lo) * rng.random((samples, 3))
    from scipy.spatial import cKDTree
    sel = np.all((x + r[:,None] > lo) & (x - r[:,None] < hi), axis=1)
    xs, rs = x[sel], r[sel]
    tree = cKDTree(xs)
    hits = tree.query_ball_point(p, rs.max())
    inside = np.fromiter((any(((p[i]-xs[j])**2).sum() < rs[j]**2 for j in h) for i, h in enumerate(hits)), bool, samples)
    return inside.mean()
if __name__ == '__main__':
    x, r = read_vtp(sys.argv[1])
    x0, x1, z0, z1, y0, y1 = map(float, sys.argv[2:8])
    f = solid_fraction(x, r, ((x0, y0, z0), (x1, y1, z1)))
    print(f"{sys.argv[1]}: solid fraction {f:.4f}, porosity {1-f:.4f} in x [{x0},{x1}] y [{y0},{y1}] z [{z0},{z1}]; top of stones {max(x[:,2]+r):.4f}")
