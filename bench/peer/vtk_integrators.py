#!/usr/bin/env python3
"""VTK's four unstructured-grid ray integrators on ptbench's segments (issue 10's peer).

Runs vtkUnstructuredGridHomogeneousRayIntegrator, vtkUnstructuredGridLinearRayIntegrator,
vtkUnstructuredGridPartialPreIntegration and vtkUnstructuredGridPreIntegration on the
segments of a `sf,sb,l` CSV (the input of `ptbench integrate`) with the same transfer
function, and writes

- OUT/vtk-<integrator>.csv: `sf,sb,l,r,g,b,a` per segment (premultiplied RGBA, one
  `Integrate` call per segment), the format of `ptbench integrate --out`;
- OUT/vtk-timing.csv: the throughput of each integrator on one core (one `Integrate`
  call over all segments, front to back, best of --repeat runs: C++ speed, no Python
  per segment), its build time (`Initialize`) and, with --reference, the RGBA RMSE
  against a `ptbench integrate --method exact` CSV of the same segments.

Install (outside the test command, see ../shared/TOOLCHAIN.md, "VTK as a peer"):

    python3 -m venv .venv-vtk && .venv-vtk/bin/pip install vtk==9.7.1 numpy

Then, from the repository root:

    ptbench integrate --tf spiky --method exact --segments S.csv --out exact.csv
    .venv-vtk/bin/python bench/peer/vtk_integrators.py --tf spiky --segments S.csv \\
        --reference exact.csv --out results/peer

Conventions (TOOLCHAIN.md): VTK's extinction is opacity / ScalarOpacityUnitDistance with
no opacity correction, its colour is not premultiplied and the emission is C(s)·τ(s).
ptbench's extinction ρ(s) per world unit is therefore given to VTK as the opacity
ρ(s)·u with the unit distance u = 1/max ρ (so every opacity value is at most 1), and the
colour knots as they are. VTK 9's linear and partial integrators use only the colour
function's knots when they split a segment, so every extinction knot is also added to
the colour function (with the colour interpolated there): without it they skip
opacity-only spikes (α RMSE 0.27 on `spiky`). Equal-scalar knots (steps) become two
knots 1e-9 of the scalar range apart (VTK's functions keep one value per scalar).
"""

import argparse
import csv
import json
import math
import os
import sys
import time

# The built-in TFs of ptbench (fits/src/tf/builtin.rs), colour (s, r, g, b) and
# extinction (s, ρ); keep in sync, or pass --tf FILE.json (ptbench's native format, e.g.
# results/stress/NAME.json from `ptbench stress`).
BUILTINS = {
    "smooth": (
        [(0.0, 0.1, 0.2, 0.9), (0.5, 0.2, 0.9, 0.3), (1.0, 0.95, 0.3, 0.1)],
        [(0.0, 0.2), (0.5, 2.0), (1.0, 4.0)],
    ),
    "spiky": (
        [(0.0, 0.2, 0.3, 0.8), (0.29, 0.2, 0.4, 0.9), (0.3, 1.0, 0.9, 0.2),
         (0.31, 0.3, 0.5, 0.9), (0.69, 0.4, 0.8, 0.4), (0.7, 1.0, 0.2, 0.1),
         (0.71, 0.5, 0.8, 0.3), (1.0, 0.9, 0.9, 0.9)],
        [(0.0, 0.1), (0.29, 0.1), (0.3, 150.0), (0.31, 0.1), (0.695, 0.1),
         (0.7, 400.0), (0.705, 0.1), (1.0, 0.5)],
    ),
    "bluntfin": (
        [(0.19, 0.05, 0.1, 0.6), (0.8, 0.1, 0.5, 0.9), (1.2, 0.2, 0.9, 0.5),
         (2.0, 0.95, 0.85, 0.2), (3.5, 1.0, 0.4, 0.1), (4.98, 1.0, 1.0, 1.0)],
        [(0.19, 0.0), (0.7, 0.02), (1.0, 0.3), (1.3, 0.05), (2.0, 0.6), (3.5, 1.5),
         (4.98, 3.0)],
    ),
    "steps": (
        [(0.0, 1.0, 0.2, 0.1), (0.5, 0.1, 0.9, 0.3), (0.5, 0.2, 0.3, 1.0),
         (1.0, 0.8, 0.8, 0.8)],
        [(0.0, 0.5), (0.3, 0.5), (0.3, 0.0), (0.6, 0.0), (0.6, 6.0), (1.0, 2.0)],
    ),
}

INTEGRATORS = [
    ("homogeneous", "vtkUnstructuredGridHomogeneousRayIntegrator"),
    ("linear", "vtkUnstructuredGridLinearRayIntegrator"),
    ("partial", "vtkUnstructuredGridPartialPreIntegration"),
    ("preintegration", "vtkUnstructuredGridPreIntegration"),
]


def load_tf(spec):
    if spec in BUILTINS:
        return BUILTINS[spec]
    with open(spec) as f:
        d = json.load(f)
    return ([tuple(p) for p in d["color_points"]], [tuple(p) for p in d["extinction_points"]])


def interp(points, s):
    """ptbench's piecewise-linear evaluation, right-continuous at equal-s knots, clamped."""
    if s <= points[0][0]:
        return points[0][1:]
    if s >= points[-1][0]:
        return points[-1][1:]
    for a, b in zip(points, points[1:]):
        if a[0] <= s < b[0]:
            t = (s - a[0]) / (b[0] - a[0])
            return tuple(x + (y - x) * t for x, y in zip(a[1:], b[1:]))
    return points[-1][1:]


def separate(points, eps):
    """Equal-scalar knots moved apart by eps (the first of a pair to the left)."""
    out = []
    for i, p in enumerate(points):
        s = p[0]
        if i + 1 < len(points) and points[i + 1][0] == s:
            s -= eps
        out.append((s,) + tuple(p[1:]))
    return out


def read_segments(path):
    rows = []
    with open(path) as f:
        lines = (l for l in f if l.strip() and not l.startswith("#"))
        r = csv.reader(lines)
        header = [h.strip() for h in next(r)]
        if header != ["sf", "sb", "l"]:
            sys.exit(f"{path}: expected the header sf,sb,l, found {header}")
        for row in r:
            rows.append(tuple(float(v) for v in row))
    return rows


def read_reference(path):
    ref = []
    with open(path) as f:
        lines = (l for l in f if l.strip() and not l.startswith("#"))
        r = csv.reader(lines)
        header = next(r)
        if header[-4:] != ["r", "g", "b", "a"]:
            sys.exit(f"{path}: expected `ptbench integrate` output with one method (r,g,b,a)")
        for row in r:
            ref.append(tuple(float(v) for v in row[-4:]))
    return ref


def build_volume(vtk, tf, lo, hi, l_max):
    color, ext = tf
    eps = 1e-9 * (hi - lo)
    rho_max = max(r for _, r in ext) or 1.0
    unit = 1.0 / rho_max
    ctf = vtk.vtkColorTransferFunction()
    # Colour knots plus every extinction knot (VTK's linear/partial integrators split at
    # colour knots only).
    # (At the separated positions of both: an opacity step's left knot needs a colour knot
    # too, or the linear integrator takes the step for a ramp across the whole interval.)
    sep_color, sep_ext = separate(color, eps), separate(ext, eps)
    knots = sorted({p[0] for p in sep_color} | {p[0] for p in sep_ext})
    cpts = {p[0]: p for p in sep_color}
    for s in knots:
        if s not in cpts:
            cpts[s] = (s,) + tuple(interp(sep_color, s))
    for s in sorted(cpts):
        ctf.AddRGBPoint(*cpts[s])
    otf = vtk.vtkPiecewiseFunction()
    for s, r in sep_ext:
        otf.AddPoint(s, r * unit)
    prop = vtk.vtkVolumeProperty()
    prop.SetColor(ctf)
    prop.SetScalarOpacity(otf)
    prop.SetScalarOpacityUnitDistance(unit)
    prop.SetInterpolationTypeToLinear()
    prop.ShadeOff()
    # A one-tetrahedron grid whose cell diagonal is l_max (vtkUnstructuredGridPreIntegration
    # takes its table's length range from the input's longest cell) and whose point
    # scalars span the TF's range.
    a = l_max / math.sqrt(3.0)
    pts = vtk.vtkPoints()
    for p in [(0, 0, 0), (a, 0, 0), (0, a, 0), (0, 0, a)]:
        pts.InsertNextPoint(*p)
    grid = vtk.vtkUnstructuredGrid()
    grid.SetPoints(pts)
    tet = vtk.vtkTetra()
    for i in range(4):
        tet.GetPointIds().SetId(i, i)
    grid.InsertNextCell(tet.GetCellType(), tet.GetPointIds())
    sc = vtk.vtkDoubleArray()
    sc.SetName("s")
    for v in (lo, hi, lo, hi):
        sc.InsertNextValue(v)
    grid.GetPointData().SetScalars(sc)
    mapper = vtk.vtkUnstructuredGridVolumeRayCastMapper()
    mapper.SetInputData(grid)
    vol = vtk.vtkVolume()
    vol.SetProperty(prop)
    vol.SetMapper(mapper)
    mapper.Update()
    return vol, sc


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--tf", required=True, help="built-in name or ptbench TF JSON file")
    ap.add_argument("--segments", required=True, help="CSV with header sf,sb,l")
    ap.add_argument("--out", required=True, help="output folder")
    ap.add_argument("--reference", help="`ptbench integrate --method exact` CSV of the segments")
    ap.add_argument("--repeat", type=int, default=5, help="timing runs (best is kept)")
    ap.add_argument("--only", help="comma-separated integrators: " +
                    ",".join(n for n, _ in INTEGRATORS))
    args = ap.parse_args()
    import vtk  # noqa: E402  (after argparse, so --help works without VTK)

    tf = load_tf(args.tf)
    knots = [p[0] for p in tf[0]] + [p[0] for p in tf[1]]
    lo, hi = min(knots), max(knots)
    segs = read_segments(args.segments)
    l_max = max(s[2] for s in segs)
    ref = read_reference(args.reference) if args.reference else None
    if ref is not None and len(ref) != len(segs):
        sys.exit("--reference has a different number of rows from --segments")
    os.makedirs(args.out, exist_ok=True)
    n = len(segs)
    lengths, near, far = vtk.vtkDoubleArray(), vtk.vtkDoubleArray(), vtk.vtkDoubleArray()
    for arr, k in ((lengths, 2), (near, 0), (far, 1)):
        arr.SetNumberOfTuples(n)
        for i, s in enumerate(segs):
            arr.SetValue(i, s[k])
    one = [vtk.vtkDoubleArray() for _ in range(3)]
    for a in one:
        a.SetNumberOfTuples(1)
    only = set(args.only.split(",")) if args.only else None
    timing = []
    for name, cls in INTEGRATORS:
        if only and name not in only:
            continue
        vol, scalars = build_volume(vtk, tf, lo, hi, l_max)
        integ = getattr(vtk, cls)()
        t0 = time.perf_counter()
        integ.Initialize(vol, scalars)
        t_init = time.perf_counter() - t0
        # Throughput: one call over all segments (composited front to back; the result is
        # not used).
        best = math.inf
        for _ in range(args.repeat):
            color = [0.0, 0.0, 0.0, 0.0]
            t0 = time.perf_counter()
            integ.Integrate(lengths, near, far, color)
            best = min(best, time.perf_counter() - t0)
        # RGBA per segment, one call each.
        rows = []
        for s in segs:
            one[0].SetValue(0, s[2])
            one[1].SetValue(0, s[0])
            one[2].SetValue(0, s[1])
            color = [0.0, 0.0, 0.0, 0.0]
            integ.Integrate(one[0], one[1], one[2], color)
            rows.append(color)
        with open(os.path.join(args.out, f"vtk-{name}.csv"), "w") as f:
            f.write(f"# vtk {vtk.vtkVersion.GetVTKVersion()} {cls}, tf {args.tf}, "
                    f"segments {args.segments}\nsf,sb,l,r,g,b,a\n")
            for s, c in zip(segs, rows):
                f.write(",".join(repr(v) for v in (*s, *c)) + "\n")
        rmse = ""
        if ref is not None:
            e = sum((c[k] - r[k]) ** 2 for c, r in zip(rows, ref) for k in range(4))
            rmse = f"{math.sqrt(e / (4 * n)):.3e}"
        timing.append((name, cls, n, n / best / 1e6, t_init, rmse))
        print(f"{name:>15}: {n / best / 1e6:8.2f} M segments/s (1 core), "
              f"Initialize {t_init * 1e3:.1f} ms, RMSE {rmse or '-'}", flush=True)
    with open(os.path.join(args.out, "vtk-timing.csv"), "w") as f:
        f.write(f"# vtk {vtk.vtkVersion.GetVTKVersion()}, tf {args.tf}, "
                f"segments {args.segments}, best of {args.repeat}\n")
        f.write("integrator,class,segments,M_per_s,initialize_s,rmse\n")
        for t in timing:
            f.write(f"{t[0]},{t[1]},{t[2]},{t[3]:.3f},{t[4]:.4f},{t[5]}\n")


if __name__ == "__main__":
    main()
