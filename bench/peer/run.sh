#!/usr/bin/env bash
# Issue 10's side-by-side measurement: ptbench and VTK's four integrators on the same
# segments and TFs, one core each. Optional, outside the test command.
#
#   bench/peer/run.sh [OUT=results/peer] [PYTHON=.venv-vtk/bin/python]
#
# Needs a release ptbench (`cargo build --release -p harness`) and, for the VTK side,
# a Python with vtk 9.7.1 (../shared/TOOLCHAIN.md, "VTK as a peer"); without it only the
# ptbench side runs.
set -euo pipefail
OUT=${1:-results/peer}
PY=${2:-.venv-vtk/bin/python}
PT=target/release/ptbench
HERE=$(dirname "$0")
mkdir -p "$OUT"
export VTK_DEFAULT_OPENGL_WINDOW=vtkEGLRenderWindow
for tf in spiky bluntfin steps; do
  case $tf in bluntfin) lo=0.19 hi=4.98 ;; *) lo=0 hi=1 ;; esac
  seg="$OUT/$tf.csv"
  python3 "$HERE/make_segments.py" "$lo" "$hi" 2 "$seg"
  "$PT" integrate --tf "$tf" --method exact --segments "$seg" --out "$OUT/$tf-exact.csv"
  # name|method|options
  for cfg in "stein|stein|" "analytic|analytic|" "partial|partial|" \
             "preint3d-128x256|preint3d|--table-size 128 --l-slices 256" \
             "poly0-lsq-128|poly0|--fit lsq --table-size 128" \
             "poly1-64|poly1|--table-size 64" "poly2-128|poly2|--table-size 128"; do
    IFS='|' read -r name method opts <<<"$cfg"
    # shellcheck disable=SC2086
    "$PT" integrate --tf "$tf" --method "$method" $opts --segments "$seg" \
      --out "$OUT/$tf-$name.csv" --timing 2>&1 | grep '^timing' | sed "s/^timing: $method/$tf $name/"
    python3 "$HERE/rmse.py" "$OUT/$tf-exact.csv" "$OUT/$tf-$name.csv" | sed "s|^.*: |$tf $name: |"
  done
  if "$PY" -c "import vtk" 2>/dev/null; then
    "$PY" "$HERE/vtk_integrators.py" --tf "$tf" --segments "$seg" \
      --reference "$OUT/$tf-exact.csv" --out "$OUT/vtk-$tf" --repeat 7 | sed "s/^ */$tf vtk-/"
  else
    echo "$tf: no vtk in $PY; VTK side skipped"
  fi
done
