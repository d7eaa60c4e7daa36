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

# Exodus II: the shared disk_out_ref (the only small Exodus file at hand).
[ -f "$SHARED/data/disk_out_ref/disk_out_ref.ex2" ] && cp "$SHARED/data/disk_out_ref/disk_out_ref.ex2" $C/exodus/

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
