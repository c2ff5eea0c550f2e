#!/usr/bin/env python3
"""`pdamp simulate --vtk` read back with VTK, as ParaView reads it.

Usage: vtk_test.py PDAMP_BINARY SOURCE_DIR. A short quickstart run writes the VTK frames and the
LAMMPS dump of the same replicate; every frame must be in the .pvd collections at its time, hold
every particle at the design's radius inside the cavity, and agree with the dump's frame.
"""
import glob
import json
import os
import subprocess
import sys
import tempfile
import xml.etree.ElementTree as ET

import vtk
from vtk.util.numpy_support import vtk_to_numpy

pdamp, source = sys.argv[1], sys.argv[2]
design = os.path.join(source, "designs", "quickstart.json")
quick = ["--set", "simulation.periods=6", "--set", "simulation.transient_periods=2",
         "--set", "simulation.settle_periods=0", "--set", "simulation.replicates=1", "--threads", "1"]
failures = []


def check(ok, what):
    if not ok:
        failures.append(what)
        print("FAIL:", what)


def simulate(*args):
    return subprocess.run([pdamp, "simulate", design, *quick, *args], capture_output=True, text=True)


def read_pvd(path):
    sets = ET.parse(path).getroot().find("Collection").findall("DataSet")
    return [(float(s.get("timestep")), s.get("file")) for s in sets]


def read_vtp(path):
    reader = vtk.vtkXMLPolyDataReader()
    reader.SetFileName(path)
    reader.Update()
    check(reader.GetErrorCode() == 0, f"{path}: VTK read error {reader.GetErrorCode()}")
    return reader.GetOutput()


def read_dump(path):
    """The LAMMPS text dump's frames: (timestep, x_lo, {id: (x, y, z)})."""
    lines = open(path).read().split("\n")
    frames, i = [], 0
    while i < len(lines) and lines[i] == "ITEM: TIMESTEP":
        step, n = int(lines[i + 1]), int(lines[i + 3])
        x_lo = float(lines[i + 5].split()[0])
        atoms = {}
        for row in lines[i + 9:i + 9 + n]:
            f = row.split()
            atoms[int(f[0])] = tuple(float(v) for v in f[2:5])
        frames.append((step, x_lo, atoms))
        i += 9 + n
    return frames


def near(a, b, rel):
    return abs(a - b) <= rel * abs(b) + 1e-15


with tempfile.TemporaryDirectory() as tmp:
    out, dump = os.path.join(tmp, "frames"), os.path.join(tmp, "run.dump")
    run = simulate("--json", "--vtk", out, "--dump", dump)
    check(run.returncode == 0, f"simulate --vtk: exit {run.returncode}: {run.stderr}")
    if run.returncode != 0:
        sys.exit(1)
    j = json.loads(run.stdout)
    d = json.load(open(design))
    count, radius = d["particles"]["count"], 0.5 * d["particles"]["diameter"]
    # dt = period / steps_per_period exactly, so the period in steps is a whole number.
    per_period = round(1 / (j["frequency_hz"] * j["dt"]))
    every = max(1, per_period // 20)  # the default of --vtk-every and --dump-every
    expected = j["steps"] // every
    check(expected >= 100, f"{expected} frames: the run is too short to test")

    particles, container = read_pvd(os.path.join(out, "particles.pvd")), read_pvd(os.path.join(out, "container.pvd"))
    check(len(particles) == expected, f"particles.pvd lists {len(particles)} frames, expected {expected}")
    check(len(container) == expected, f"container.pvd lists {len(container)} frames, expected {expected}")
    check(len(glob.glob(os.path.join(out, "*.vtp"))) == 2 * expected, "the folder holds other .vtp files")
    check(not glob.glob(os.path.join(tmp, "*.tmp.*")), "a temporary folder is left beside the output")
    dump_frames = read_dump(dump)
    check(len(dump_frames) == expected, f"the dump has {len(dump_frames)} frames, expected {expected}")

    worst = 0.0  # deepest a particle's surface reaches past a wall, in radii
    for k, ((t, pfile), (tc, cfile)) in enumerate(zip(particles, container)):
        # A watcher sees steps every, 2 every, ...: frame k is at (k + 1) every dt.
        check(near(t, (k + 1) * every * j["dt"], 1e-9), f"frame {k}: time {t}")
        check(t == tc, f"frame {k}: particles at t = {t}, container at t = {tc}")
        p, c = read_vtp(os.path.join(out, pfile)), read_vtp(os.path.join(out, cfile))
        check(p.GetNumberOfPoints() == count, f"{pfile}: {p.GetNumberOfPoints()} points, expected {count}")
        check(p.GetNumberOfVerts() == count, f"{pfile}: {p.GetNumberOfVerts()} vertex cells")
        pd = p.GetPointData()
        for name in ("velocity", "angular_velocity"):
            a = pd.GetArray(name)
            check(a is not None and a.GetNumberOfComponents() == 3 and a.GetNumberOfTuples() == count,
                  f"{pfile}: {name} is not a 3-vector a particle")
        r = vtk_to_numpy(pd.GetArray("radius"))
        check(all(v == radius for v in r), f"{pfile}: radii {list(r)}, the design's {radius}")
        ids = vtk_to_numpy(pd.GetArray("id"))
        xyz = vtk_to_numpy(p.GetPoints().GetData())
        lo, hi = c.GetBounds()[0::2], c.GetBounds()[1::2]
        check(c.GetNumberOfLines() == 12, f"{cfile}: {c.GetNumberOfLines()} edges, a box has 12")
        check(near(hi[0] - lo[0], d["container"]["length"], 1e-12) and lo[1] == 0 and lo[2] == 0,
              f"{cfile}: cavity {lo} to {hi}")
        for i in range(count):
            for a in range(3):
                worst = max(worst, (lo[a] + r[i] - xyz[i][a]) / r[i], (xyz[i][a] + r[i] - hi[a]) / r[i])
        step, x_lo, atoms = dump_frames[k]
        check(step == (k + 1) * every, f"dump frame {k}: timestep {step}")
        # The dump prints 9 significant digits; the VTK files the shortest exact decimal.
        check(near(lo[0], x_lo, 1e-8), f"frame {k}: container at x = {lo[0]}, the dump's box at {x_lo}")
        for i in range(count):
            q = atoms[int(ids[i])]
            check(all(near(xyz[i][a], q[a], 1e-8) for a in range(3)),
                  f"frame {k}: particle {ids[i]} at {list(xyz[i])}, the dump's at {q}")
    # Contacts are penalty springs: a surface enters a wall by the overlap, a few % of r here.
    check(worst < 0.05, f"a particle reaches {worst:.3f} radii past a wall")
    print(f"{expected} frames of {count} particles (every {every} steps); deepest wall overlap {worst:.4f} r")

    # A cylinder (axis along z) of two cavities, which share the cavity frame: its floor and roof
    # circles and four vertical edges, the particles within it, each particle's cavity.
    cyl_out = os.path.join(tmp, "cylinder")
    cyl = simulate("--set", 'container={"shape": "cylinder", "diameter": 0.03, "height": 0.03, "units": 2}',
                   "--vtk", cyl_out)
    check(cyl.returncode == 0, f"simulate --vtk, a cylinder: exit {cyl.returncode}: {cyl.stderr}")
    frames = read_pvd(os.path.join(cyl_out, "particles.pvd")) if cyl.returncode == 0 else []
    check(len(frames) == expected, f"a cylinder: {len(frames)} frames, expected {expected}")
    worst = 0.0
    for k, (t, pfile) in enumerate(frames):
        p = read_vtp(os.path.join(cyl_out, pfile))
        c = read_vtp(os.path.join(cyl_out, pfile.replace("particles", "container")))
        check(p.GetNumberOfPoints() == 2 * count, f"{pfile}: {p.GetNumberOfPoints()} points, expected {2 * count}")
        check(c.GetNumberOfLines() == 6, f"{pfile}'s container: {c.GetNumberOfLines()} lines, expected 6")
        units = sorted(vtk_to_numpy(p.GetPointData().GetArray("unit")))
        check(units == [0] * count + [1] * count, f"{pfile}: cavities {units}")
        b = c.GetBounds()
        R = 0.5 * (b[1] - b[0])
        check(near(2 * R, 0.03, 1e-12) and near(b[3] - b[2], 0.03, 1e-12), f"{pfile}'s container: bounds {b}")
        for q in vtk_to_numpy(p.GetPoints().GetData()):
            rho = ((q[0] - b[0] - R) ** 2 + (q[1] - b[2] - R) ** 2) ** 0.5
            worst = max(worst, (rho + radius - R) / radius, (radius - q[2]) / radius, (q[2] + radius - b[5]) / radius)
    check(worst < 0.05, f"a cylinder: a particle reaches {worst:.3f} radii past a wall")

    # A folder with files in it is refused, and left as it was.
    before = sorted(os.listdir(out))
    again = simulate("--vtk", out)
    check(again.returncode == 2 and "--vtk" in again.stderr, f"a full folder: exit {again.returncode}: {again.stderr}")
    check(sorted(os.listdir(out)) == before, "a refused run changed the folder")
    # A run stopped at --time-limit leaves neither the folder nor its temporary.
    stopped_out = os.path.join(tmp, "stopped")
    stopped = simulate("--set", "simulation.periods=3000", "--time-limit", "0.3", "--vtk", stopped_out)
    check(stopped.returncode == 124, f"a stopped run: exit {stopped.returncode}: {stopped.stderr}")
    check(not os.path.exists(stopped_out), "a stopped run left its folder")
    check(not glob.glob(os.path.join(tmp, "*.tmp.*")), "a stopped run left its temporary folder")

if failures:
    print(f"{len(failures)} failure(s)")
    sys.exit(1)
print("ok")
