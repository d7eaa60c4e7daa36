#!/usr/bin/env bash
# Issue 10's side-by-side measurement: ptbench and VTK's four integrators on the same
# segments and TFs, one core each. Optional, outside the test command.
#
#   [ROUNDS=5] bench/peer/run.sh [OUT=results/peer] [PYTHON=.venv-vtk/bin/python]
#
# Needs a release ptbench (`cargo build --release -p harness`) and, for the VTK side,
# a Python with vtk 9.7.1 (../shared/TOOLCHAIN.md, "VTK as a peer"); without it only the
# ptbench side runs.
#
# This VM's one-core speed moves by up to 2x between minutes, so a ratio of two figures
# taken minutes apart is not a measurement. The script therefore runs ROUNDS rounds, each
# timing VTK's integrators, every ptbench configuration and VTK's again on one TF back to back,
# and appends every figure to OUT/rounds.csv (round, tf, side, config, M/s, RMSE);
# `bench/peer/table.py OUT` turns it into the side-by-side table with the median of the
# per-round ratios and their range. The RMSEs are computed in round 1 (they are
# deterministic).
set -euo pipefail
OUT=${1:-results/peer}
PY=${2:-.venv-vtk/bin/python}
ROUNDS=${ROUNDS:-5}
PT=target/release/ptbench
HERE=$(dirname "$0")
mkdir -p "$OUT"
export VTK_DEFAULT_OPENGL_WINDOW=vtkEGLRenderWindow
ROWS="$OUT/rounds.csv"
{
  echo "# bench/peer/run.sh, ROUNDS=$ROUNDS, commit $(git rev-parse --short HEAD 2>/dev/null || echo unknown)$(git diff --quiet 2>/dev/null || echo '+dirty'), $(date -u +%FT%TZ), $(uname -n), $(nproc) cores, load $(cut -d' ' -f1-3 /proc/loadavg)"
  echo "round,tf,side,config,M_per_s,rmse"
} >"$ROWS"
# name|method|options
CONFIGS=("stein|stein|" "stein-1024|stein|--stein-texels 1024" "stein-512|stein|--stein-texels 512"
  "stein-nearest|stein|--stein-filter nearest" "stein-nearest-512|stein|--stein-filter nearest --stein-texels 512"
  "analytic|analytic|" "partial|partial|"
  "preint3d-128x256|preint3d|--table-size 128 --l-slices 256"
  "poly0-lsq-128|poly0|--fit lsq --table-size 128"
  "poly0-32|poly0|--table-size 32" "poly0-lsq-32|poly0|--fit lsq --table-size 32"
  "poly1-64|poly1|--table-size 64" "poly2-128|poly2|--table-size 128")
declare -A RMSE
for tf in spiky bluntfin steps; do
  case $tf in bluntfin) lo=0.19 hi=4.98 ;; *) lo=0 hi=1 ;; esac
  seg="$OUT/$tf.csv"
  python3 "$HERE/make_segments.py" "$lo" "$hi" 2 "$seg"
  "$PT" integrate --tf "$tf" --method exact --segments "$seg" --out "$OUT/$tf-exact.csv"
done
HAVE_VTK=0
"$PY" -c "import vtk" 2>/dev/null && HAVE_VTK=1
# VTK's four integrators on TF $2 in round $1: one row each.
vtk_side() {
  local round=$1 tf=$2
  "$PY" "$HERE/vtk_integrators.py" --tf "$tf" --segments "$OUT/$tf.csv" \
    --reference "$OUT/$tf-exact.csv" --out "$OUT/vtk-$tf" --repeat 7 |
    sed "s/^ */round $round: $tf vtk-/"
  grep -v '^#' "$OUT/vtk-$tf/vtk-timing.csv" | tail -n +2 |
    awk -F, -v r="$round" -v t="$tf" '{print r "," t ",vtk," $1 "," $4 "," $6}' >>"$ROWS"
}
for round in $(seq 1 "$ROUNDS"); do
  for tf in spiky bluntfin steps; do
    seg="$OUT/$tf.csv"
    # VTK's side before and after ptbench's (two rows a round; table.py takes their
    # geometric mean), so that a drift of the VM's speed during the round cancels to first
    # order instead of landing on one side of the ratio.
    if [ "$HAVE_VTK" = 1 ]; then vtk_side "$round" "$tf"; fi
    for cfg in "${CONFIGS[@]}"; do
      IFS='|' read -r name method opts <<<"$cfg"
      # shellcheck disable=SC2086
      line=$("$PT" integrate --tf "$tf" --method "$method" $opts --segments "$seg" \
        --out "$OUT/$tf-$name.csv" --timing --render-path 2>&1 | grep '^timing')
      echo "round $round: ${line/#timing: $method/$tf $name}"
      mps=$(sed -E 's/.*: ([0-9.]+) M segments\/s on 1 core.*/\1/' <<<"$line")
      if [ "$round" = 1 ]; then
        RMSE[$tf-$name]=$(python3 "$HERE/rmse.py" "$OUT/$tf-exact.csv" "$OUT/$tf-$name.csv" |
          sed -E 's/.*RMSE ([0-9.e+-]+).*/\1/')
      fi
      echo "$round,$tf,ptbench,$name,$mps,${RMSE[$tf-$name]}" >>"$ROWS"
    done
    if [ "$HAVE_VTK" = 1 ]; then
      vtk_side "$round" "$tf"
    else
      echo "$tf: no vtk in $PY; VTK side skipped"
    fi
  done
done
echo "wrote $ROWS; the table: python3 $HERE/table.py $OUT"
