#!/usr/bin/env bash
# Fills fuzz/corpus/<target>/ with small seed inputs: files written by ptbench's own writers
# (VTK export of small presets), hand-made PLOT3D / TF / CSV files, the project's sweep
# files, and copies of the small files of ../shared/data and ../shared/golden where that
# folder exists (copies only: nothing of ../shared is committed). Run from fuzz/:
#   ./seeds.sh [path/to/ptbench]
set -euo pipefail
cd "$(dirname "$0")"
PTBENCH=${1:-../target/release/ptbench}
SHARED=${PTBENCH_SHARED:-../../shared}
C=corpus
mkdir -p $C/vtk $C/plot3d $C/exodus $C/tf_json $C/sweep_toml $C/segments_csv

# VTK: the project's writer, binary and ASCII, on small presets.
if [ -x "$PTBENCH" ]; then
  for p in prototype:40 cavity:200 slivers:100; do
    n=${p//:/_}
    "$PTBENCH" export "$p" --out "$C/vtk/$n.bin.vtk" >/dev/null
    "$PTBENCH" export "$p" --out "$C/vtk/$n.ascii.vtk" --ascii >/dev/null
  done
else
  echo "no ptbench binary at $PTBENCH: build it (cargo build --release) for the VTK seeds" >&2
fi
printf '# vtk DataFile Version 2.0\nt\nASCII\nDATASET UNSTRUCTURED_GRID\nPOINTS 5 double\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n1 1 1\nCELLS 2 10\n4 0 1 2 3\n4 1 2 3 4\nCELL_TYPES 2\n10\n10\nPOINT_DATA 5\nSCALARS rho double 1\nLOOKUP_TABLE default\n0 1 2 3 4\n' > $C/vtk/tiny.vtk
[ -f "$SHARED/data/tetra_mesh_small/tetraMesh.vtk" ] && cp "$SHARED/data/tetra_mesh_small/tetraMesh.vtk" $C/vtk/

# PLOT3D: `len (u32 LE) | xyz | q`, hand-made 3x3x2 grids (big-endian float32), with and
# without a solution, with IBLANK, and one with Fortran record markers (refused).
python3 - "$C/plot3d" <<'PY'
import struct, sys, os
out = sys.argv[1]
def grid(d, iblank=False, markers=False):
    n = d[0]*d[1]*d[2]
    pts = [(i, j, k) for k in range(d[2]) for j in range(d[1]) for i in range(d[0])]
    body = struct.pack('>3i', *d)
    co = b''.join(struct.pack('>%df' % n, *[p[a] + 0.1*((p[0]*7 + p[1]*3 + a) % 5) for p in pts]) for a in range(3))
    if iblank:
        co += struct.pack('>%di' % n, *[1 if (p[0] + p[1]) % 4 else 0 for p in pts])
    if markers:
        return struct.pack('>i', 12) + body + struct.pack('>i', 12) + struct.pack('>i', len(co)) + co + struct.pack('>i', len(co))
    return body + co
def q(d):
    n = d[0]*d[1]*d[2]
    return struct.pack('>3i', *d) + struct.pack('>4f', 0.5, 0, 1e5, 0) + struct.pack('>%df' % (5*n), *[0.1*(i % 17) + 0.2 for i in range(5*n)])
def put(name, xyz, qq=b''):
    open(os.path.join(out, name), 'wb').write(struct.pack('<I', len(xyz)) + xyz + qq)
d = (3, 3, 2)
put('grid_q', grid(d), q(d))
put('grid_only', grid(d))
put('grid_iblank_q', grid(d, iblank=True), q(d))
put('grid_markers', grid(d, markers=True))
put('grid_q_mismatch', grid(d), q((3, 2, 2)))
PY

# Exodus II: tiny netCDF-3 classic files written here (a 700 KB seed such as the shared
# disk_out_ref.ex2 runs at a few executions per second; point libFuzzer at it separately).
python3 - "$C/exodus" <<'PY'
import struct, sys, os
out = sys.argv[1]
def pad(b): return b + b'\0' * (-len(b) % 4)
def name(s): return struct.pack('>I', len(s)) + pad(s.encode())
def exodus(points, tets, scal, elem_type='TETRA', cdf=1):
    nn, ne = len(points), len(tets)
    dims = [('len_name', 8), ('time_step', 1), ('num_dim', 3), ('num_nodes', nn), ('num_elem', ne),
            ('num_el_blk', 1), ('num_el_in_blk1', ne), ('num_nod_per_el1', 4), ('num_nod_var', 1)]
    di = {d[0]: i for i, d in enumerate(dims)}
    DOUBLE, INT, CHAR = 6, 4, 2
    size = {DOUBLE: 8, INT: 4, CHAR: 1}
    vars_ = [
        ('coordx', ['num_nodes'], DOUBLE, [], struct.pack('>%dd' % nn, *[p[0] for p in points])),
        ('coordy', ['num_nodes'], DOUBLE, [], struct.pack('>%dd' % nn, *[p[1] for p in points])),
        ('coordz', ['num_nodes'], DOUBLE, [], struct.pack('>%dd' % nn, *[p[2] for p in points])),
        ('connect1', ['num_el_in_blk1', 'num_nod_per_el1'], INT, [('elem_type', elem_type)],
         struct.pack('>%di' % (4 * ne), *[v + 1 for t in tets for v in t])),
        ('name_nod_var', ['num_nod_var', 'len_name'], CHAR, [], b'rho\0\0\0\0\0'),
        ('vals_nod_var1', ['time_step', 'num_nodes'], DOUBLE, [], struct.pack('>%dd' % nn, *scal)),
    ]
    def header(begins):
        h = b'CDF' + bytes([cdf]) + struct.pack('>I', 0)
        h += struct.pack('>II', 0x0A, len(dims)) + b''.join(name(n) + struct.pack('>I', l) for n, l in dims)
        h += struct.pack('>II', 0, 0)
        h += struct.pack('>II', 0x0B, len(vars_))
        for (vn, vd, ty, at, data), b in zip(vars_, begins):
            h += name(vn) + struct.pack('>I', len(vd)) + b''.join(struct.pack('>I', di[d]) for d in vd)
            if at:
                h += struct.pack('>II', 0x0C, len(at))
                for an, av in at:
                    h += name(an) + struct.pack('>II', CHAR, len(av)) + pad(av.encode())
            else:
                h += struct.pack('>II', 0, 0)
            h += struct.pack('>II', ty, len(pad(data)))
            h += struct.pack('>I', b) if cdf == 1 else struct.pack('>Q', b)
        return h
    h = header([0] * len(vars_))
    begins, off = [], len(h)
    for v in vars_:
        begins.append(off)
        off += len(pad(v[4]))
    return header(begins) + b''.join(pad(v[4]) for v in vars_)
pts = [(0, 0, 0), (1, 0, 0), (0, 1, 0), (0, 0, 1), (1, 1, 1)]
open(os.path.join(out, 'two_tets.ex2'), 'wb').write(exodus(pts, [(0, 1, 2, 3), (1, 2, 3, 4)], [0, 1, 2, 3, 4]))
open(os.path.join(out, 'two_tets_64bit.ex2'), 'wb').write(exodus(pts, [(0, 1, 2, 3), (1, 2, 3, 4)], [0, 1, 2, 3, 4], cdf=2))
open(os.path.join(out, 'one_tet.ex2'), 'wb').write(exodus(pts[:4], [(0, 1, 2, 3)], [0, 1, 2, 3]))
PY

# TF JSON: native and ParaView forms by hand, and the golden TFs.
printf '{"name":"t","color_points":[[0,1,0,0],[1,0,0,1]],"extinction_points":[[0,0],[0.5,4],[1,1]]}' > $C/tf_json/native.json
printf '[{"Name":"pv","ColorSpace":"RGB","Points":[0,0,0.5,0,1,1,0.5,0],"RGBPoints":[0,1,0,0,1,0,0,1]}]' > $C/tf_json/paraview.json
for f in tf_golden.json tf_cylinder.json; do
  [ -f "$SHARED/golden/$f" ] && cp "$SHARED/golden/$f" $C/tf_json/
done

# Sweep TOML: the project's own sweep files.
cp ../harness/sweeps/*.toml $C/sweep_toml/

# Segment CSV.
printf 'sf,sb,l\n0.1,0.9,1\n0.5,0.5,0\n# comment\n0.2,0.3,1e-300\n' > $C/segments_csv/small.csv
printf '\xef\xbb\xbfsf,sb,l\n0,1,2\n' > $C/segments_csv/bom.csv
[ -f "$SHARED/golden/segments_golden.csv" ] && head -50 "$SHARED/golden/segments_golden.csv" > $C/segments_csv/golden_head.csv
ls -R $C | head -50
