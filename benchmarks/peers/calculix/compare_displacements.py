"""Compares CalculiX's nodal displacements (the last *NODE PRINT block of a
.dat file) with trackbed's (lines "node ux uy uz").
Usage: compare_displacements.py CCX.dat OURS.txt TOLERANCE
Prints the largest difference relative to the largest CalculiX displacement;
exit status 1 if it exceeds TOLERANCE. CalculiX prints 7 significant digits,
so agreement is expected to about 1e-6 of the peak displacement."""
import sys


def ccx_last_block(path):
    blocks, cur = [], None
    with open(path) as f:
        for line in f:
            if "displacements" in line:
                cur = {}
                blocks.append(cur)
                continue
            t = line.split()
            if cur is not None and len(t) == 4:
                try:
                    cur[int(t[0])] = [float(v) for v in t[1:]]
                except ValueError:
                    pass
    if not blocks:
        sys.exit("no displacement block in %s" % path)
    return blocks[-1]


def ours(path):
    d = {}
    with open(path) as f:
        for line in f:
            t = line.split()
            d[int(t[0])] = [float(v) for v in t[1:]]
    return d


ccx_path, ours_path, tol = sys.argv[1], sys.argv[2], float(sys.argv[3])
a, b = ccx_last_block(ccx_path), ours(ours_path)
if sorted(a) != sorted(b):
    sys.exit("node ids differ: %d in CalculiX, %d in ours" % (len(a), len(b)))
peak = max(abs(v) for u in a.values() for v in u)
diff, worst = 0.0, None
for n, u in a.items():
    for c in range(3):
        d = abs(u[c] - b[n][c])
        if d > diff:
            diff, worst = d, (n, c)
rel = diff / peak
print("%s: %d nodes, peak |u| %.6e m, max |u_ours - u_ccx| %.3e m (%.2e of peak, node %d comp %s)"
      % (ccx_path.split("/")[-1], len(a), peak, diff, rel, worst[0], "xyz"[worst[1]]))
sys.exit(0 if rel <= tol else 1)
