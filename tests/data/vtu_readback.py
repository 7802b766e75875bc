"""Reads a .vtu written by trackbed's vtu writer with VTK's own XML reader and
checks it against the closed-form fields the C++ test wrote (vtu_test.cpp).
Usage: python3 vtu_readback.py FILE.vtu NPOINTS NCELLS [FILE.pvd NSTEPS]
Exit status 0 and "OK" on success; a message and status 1 otherwise."""
import os
import sys
import xml.etree.ElementTree as ET

import vtk


def fail(msg):
    print("FAIL:", msg)
    sys.exit(1)


path, npts, ncells = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
reader = vtk.vtkXMLUnstructuredGridReader()
reader.SetFileName(path)
reader.Update()
if reader.GetErrorCode() != 0:
    fail("VTK reader error code %d" % reader.GetErrorCode())
grid = reader.GetOutput()
if grid.GetNumberOfPoints() != npts or grid.GetNumberOfCells() != ncells:
    fail("counts %d/%d" % (grid.GetNumberOfPoints(), grid.GetNumberOfCells()))
for c in range(ncells):
    if grid.GetCellType(c) != vtk.VTK_QUADRATIC_HEXAHEDRON:
        fail("cell %d has type %d" % (c, grid.GetCellType(c)))

pd, cd = grid.GetPointData(), grid.GetCellData()
affine, u, sigma = pd.GetArray("affine"), pd.GetArray("u"), pd.GetArray("sigma")
if affine is None or u is None or sigma is None:
    fail("point arrays missing")
if u.GetNumberOfComponents() != 3 or sigma.GetNumberOfComponents() != 6:
    fail("component counts")
for i in range(npts):
    x, y, z = grid.GetPoint(i)
    want = [x + 2 * y + 3 * z]
    want_u = [x, y * y, -z]
    want_s = [x, y, z, x + y, y + z, x + z]
    got = [affine.GetValue(i)]
    got_u = list(u.GetTuple3(i))
    got_s = list(sigma.GetTuple(i))
    for a, b in zip(got + got_u + got_s, want + want_u + want_s):
        if abs(a - b) > 1e-12:
            fail("point %d: field %r != %r" % (i, got + got_u + got_s, want + want_u + want_s))

# Per-cell volume as VTK integrates the quadratic hexahedron (its own node
# order) against the volume computed in C++ with mesh.hpp's order.
sizes = vtk.vtkCellSizeFilter()
sizes.SetInputData(grid)
sizes.ComputeVolumeOn()
sizes.Update()
vol = sizes.GetOutput().GetCellData().GetArray("Volume")
ours, block = cd.GetArray("volume"), cd.GetArray("block")
if vol is None or ours is None or block is None:
    fail("cell arrays missing")
for c in range(ncells):
    if abs(vol.GetValue(c) - ours.GetValue(c)) > 1e-9 * abs(ours.GetValue(c)):
        fail("cell %d: VTK volume %.15g, ours %.15g" % (c, vol.GetValue(c), ours.GetValue(c)))
    if block.GetValue(c) != int(cd.GetArray("expected_block").GetValue(c)):
        fail("cell %d block" % c)

if len(sys.argv) > 4:
    pvd, nsteps = sys.argv[4], int(sys.argv[5])
    sets = ET.parse(pvd).getroot().find("Collection").findall("DataSet")
    if len(sets) != nsteps:
        fail("pvd has %d data sets" % len(sets))
    for k, ds in enumerate(sets):
        f = os.path.join(os.path.dirname(pvd), ds.get("file"))
        r = vtk.vtkXMLUnstructuredGridReader()
        r.SetFileName(f)
        r.Update()
        if r.GetOutput().GetNumberOfCells() != ncells:
            fail("pvd step %d (%s) unreadable" % (k, f))
        if abs(float(ds.get("timestep")) - 0.5 * k) > 1e-15:
            fail("pvd step %d time %s" % (k, ds.get("timestep")))
print("OK")
