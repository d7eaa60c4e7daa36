#!/usr/bin/env python3
"""RGBA RMSE of `ptbench integrate` (or vtk_integrators.py) outputs against a reference.

    python3 bench/peer/rmse.py REFERENCE.csv A.csv [B.csv ...]

Each file: `sf,sb,l,r,g,b,a` (one method) or `sf,sb,l,<m>_r,<m>_g,<m>_b,<m>_a,...`
(several, each reported); `#` lines are comments. Rows must be the same segments in the
same order. Plain Python, no dependencies.
"""

import csv
import math
import sys


def read(path):
    with open(path) as f:
        r = csv.reader(l for l in f if l.strip() and not l.startswith("#"))
        header = next(r)
        rows = [[float(v) for v in row] for row in r]
    names = []
    for k in range(3, len(header), 4):
        h = header[k]
        names.append(h[:-2] if h.endswith("_r") else path)
    return names, rows


def main():
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    _, ref = read(sys.argv[1])
    for path in sys.argv[2:]:
        names, rows = read(path)
        if len(rows) != len(ref):
            sys.exit(f"{path}: {len(rows)} rows, reference {len(ref)}")
        for m, name in enumerate(names):
            c = 3 + 4 * m
            e = sum((row[c + k] - r[3 + k]) ** 2 for row, r in zip(rows, ref) for k in range(4))
            print(f"{name}: RGBA RMSE {math.sqrt(e / (4 * len(ref))):.3e}")


if __name__ == "__main__":
    main()
