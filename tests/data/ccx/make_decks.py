#!/usr/bin/env python3
"""Writes the two static CalculiX decks of tests/continuum/abaqus_deck_ccx_test.cpp.

The references next to them (<deck>.dat) are CalculiX 2.20's output for these
decks (Debian 12 package calculix-ccx), made by
    cd tests/data/ccx && python3 make_decks.py && ccx -i cantilever && ccx -i block
and committed, because CI has no ccx. The meshes are structured hex20 grids,
node and element ids numbered from 1 in the order written.
"""


def grid(nx, ny, nz, lx, ly, lz, x0=(0.0, 0.0, 0.0)):
    """Serendipity grid: node ids by (i, j, k) on the doubled lattice, elements."""
    ids = {}
    nodes = []
    for k in range(2 * nz + 1):
        for j in range(2 * ny + 1):
            for i in range(2 * nx + 1):
                if (i % 2) + (j % 2) + (k % 2) > 1:
                    continue
                ids[(i, j, k)] = len(nodes) + 1
                nodes.append((x0[0] + lx * i / (2 * nx), x0[1] + ly * j / (2 * ny),
                              x0[2] + lz * k / (2 * nz)))
    # mesh.hpp / C3D20 order in (xi, eta, zeta) steps of the doubled lattice.
    corners = [(0, 0, 0), (2, 0, 0), (2, 2, 0), (0, 2, 0), (0, 0, 2), (2, 0, 2), (2, 2, 2),
               (0, 2, 2)]
    mids = [(1, 0, 0), (2, 1, 0), (1, 2, 0), (0, 1, 0), (1, 0, 2), (2, 1, 2), (1, 2, 2),
            (0, 1, 2), (0, 0, 1), (2, 0, 1), (2, 2, 1), (0, 2, 1)]
    elems = []
    for k in range(nz):
        for j in range(ny):
            for i in range(nx):
                elems.append([ids[(2 * i + a, 2 * j + b, 2 * k + c)] for a, b, c in corners + mids])
    return ids, nodes, elems


def write_mesh(f, nodes, elems, etype, elset_of):
    f.write("*NODE, NSET=NALL\n")
    for n, x in enumerate(nodes, 1):
        f.write(f"{n}, {x[0]!r}, {x[1]!r}, {x[2]!r}\n")
    blocks = {}
    for e, conn in enumerate(elems, 1):
        blocks.setdefault(elset_of(e), []).append((e, conn))
    for name, members in blocks.items():
        f.write(f"*ELEMENT, TYPE={etype}, ELSET={name}\n")
        for e, c in members:
            f.write(", ".join(str(v) for v in [e] + c[:15]) + ",\n")
            f.write(", ".join(str(v) for v in c[15:]) + "\n")


def id_lines(f, ids):
    ids = sorted(ids)
    for s in range(0, len(ids), 16):
        f.write(", ".join(str(v) for v in ids[s:s + 16]) + "\n")


def cantilever():
    # 1.0 x 0.1 x 0.2 m steel beam, 5 x 1 x 2 C3D20 (full 3x3x3), clamped at x = 0,
    # tip loads by *CLOAD on a node set and on single nodes; the step moves the clamp
    # by 10 um in x.
    nx, ny, nz = 5, 1, 2
    ids, nodes, elems = grid(nx, ny, nz, 1.0, 0.1, 0.2)
    with open("cantilever.inp", "w") as f:
        f.write("*HEADING\nhex20 cantilever under tip loads (trackbed test reference)\n")
        write_mesh(f, nodes, elems, "C3D20", lambda e: "BEAM")
        f.write("*NSET, NSET=CLAMP\n")
        id_lines(f, [v for (i, j, k), v in ids.items() if i == 0])
        f.write("*NSET, NSET=TIP\n")
        id_lines(f, [v for (i, j, k), v in ids.items() if i == 2 * nx])
        f.write("*ELSET, ELSET=EALL, GENERATE\n1, 10, 1\n")
        f.write("*MATERIAL, NAME=STEEL\n*ELASTIC\n2.1E11, 0.3\n*DENSITY\n7850.\n")
        f.write("*SOLID SECTION, ELSET=EALL, MATERIAL=STEEL\n")
        f.write("*BOUNDARY\nCLAMP, 1, 3\n")
        # The clamp's x given again in the step: the later value holds (as in CalculiX).
        f.write("*STEP\n*STATIC\n*BOUNDARY\nCLAMP, 1, 1, 1.E-5\n*CLOAD\nTIP, 3, -100.\n")
        f.write(f"{ids[(2 * nx, 0, 2 * nz)]}, 2, 250.\n")
        f.write(f"{ids[(2 * nx, 2 * ny, 2 * nz)]}, 1, 1.E3\n")
        f.write("*NODE PRINT, NSET=NALL\nU, RF\n*END STEP\n")


def block():
    # 1 x 1 x 1 m soil block, 2 x 2 x 2 C3D20R (reduced 2x2x2), two layers of two
    # materials; bottom clamped, face x = 1 pushed in by a prescribed 1 mm, the
    # symmetry plane y = 0 on rollers; gravity, 20 kPa on the top and 5 kPa on x = 0
    # (*DLOAD P2, P6), 3 kPa on y = 1 (*DSLOAD on a surface).
    n = 2
    ids, nodes, elems = grid(n, n, n, 1.0, 1.0, 1.0)
    with open("block.inp", "w") as f:
        f.write("*HEADING\nsoil block under gravity, pressure and a prescribed displacement\n")
        write_mesh(f, nodes, elems, "C3D20R", lambda e: "LOWER" if e <= 4 else "UPPER")
        f.write("*NSET, NSET=BOTTOM\n")
        id_lines(f, [v for (i, j, k), v in ids.items() if k == 0])
        f.write("*NSET, NSET=PUSHED\n")
        id_lines(f, [v for (i, j, k), v in ids.items() if i == 2 * n and k > 0])
        f.write("*NSET, NSET=YSYM\n")
        id_lines(f, [v for (i, j, k), v in ids.items() if j == 0 and k > 0])
        f.write("*ELSET, ELSET=TOPS, GENERATE\n5, 8\n")
        f.write("*ELSET, ELSET=WEST\n1, 3, 5, 7\n")
        f.write("*SURFACE, NAME=NORTH, TYPE=ELEMENT\n3, S5\n4, S5\n7, S5\n8, S5\n")
        f.write("*MATERIAL, NAME=CLAY\n*ELASTIC\n3.E7, 0.35\n*DENSITY\n1900.\n")
        f.write("*MATERIAL, NAME=GRAVEL\n*ELASTIC\n1.2E8, 0.25\n*DENSITY\n2100.\n")
        f.write("*SOLID SECTION, ELSET=LOWER, MATERIAL=CLAY\n")
        f.write("*SOLID SECTION, ELSET=UPPER, MATERIAL=GRAVEL\n")
        f.write("*BOUNDARY\nBOTTOM, 1, 3\nYSYM, 2, 2\n")
        f.write("*STEP\n*STATIC\n1., 1.\n")
        f.write("*BOUNDARY\nPUSHED, 1, 1, -1.E-3\n")
        f.write("*DLOAD\nLOWER, GRAV, 9.81, 0., 0., -1.\nUPPER, GRAV, 9.81, 0., 0., -1.\n")
        f.write("TOPS, P2, 2.E4\nWEST, P6, 5.E3\n*DSLOAD\nNORTH, P, 3.E3\n")
        f.write("*NODE PRINT, NSET=NALL\nU, RF\n*END STEP\n")


if __name__ == "__main__":
    cantilever()
    block()
