#!/usr/bin/env bash
# Issue 11's device check: the wgpu renderer's frame rate on the paper-size presets and the
# GPU table build (`--build gpu`) time, for a machine with a real GPU. See README.md here.
#
#   bench/gpu/run.sh prepare       # here (cargo works): release build, stripped copies in bench/gpu/bin
#   bench/gpu/run.sh [OUT]         # measure; OUT defaults to $OUT, else results/gpu
#
# Environment: SIZE (1280x960), MESHES (the five paper sizes), METHODS (poly2 poly4
# preint3d), FRAMES (3), BUILD_N / BUILD_K (the GPU build's texels per axis and slices:
# 256 64), STEP_TIMEOUT (s per render, 150), REQUIRE_GPU (1: refuse a CPU-emulated adapter
# such as lavapipe; 0 to measure on one anyway, e.g. to try the script with SIZE=64x48).
set -euo pipefail
HERE=$(cd "$(dirname "$0")" && pwd)
ROOT=$(cd "$HERE/../.." && pwd)
BIN=$HERE/bin

if [[ ${1:-} == prepare ]]; then
  cd "$ROOT"
  cargo build --release -p harness
  cargo build --release -p renderers --example gpu_build --example filter_probe
  mkdir -p "$BIN"
  strip -o "$BIN/ptbench" target/release/ptbench
  strip -o "$BIN/gpu_build" target/release/examples/gpu_build
  strip -o "$BIN/filter_probe" target/release/examples/filter_probe
  ls -la "$BIN"
  exit 0
fi

OUTDIR=${1:-${OUT:-$ROOT/results/gpu}}
SIZE=${SIZE:-1280x960}
MESHES=${MESHES:-prototype buckyball bluntfin-size bonsai-size trumpet-size}
METHODS=${METHODS:-poly2 poly4 preint3d}
FRAMES=${FRAMES:-3}
BUILD_N=${BUILD_N:-256}
BUILD_K=${BUILD_K:-64}
STEP_TIMEOUT=${STEP_TIMEOUT:-150}
REQUIRE_GPU=${REQUIRE_GPU:-1}
mkdir -p "$OUTDIR"
T0=$(date +%s)
say() { echo "[$(($(date +%s) - T0)) s] $*"; }

# The binaries: the stripped copies of `prepare` (carried to a machine without cargo),
# else the release build, else build it where cargo exists.
pick() {
  if [[ -x $BIN/$1 ]]; then echo "$BIN/$1"
  elif [[ -x $ROOT/target/release/$2 ]]; then echo "$ROOT/target/release/$2"
  fi
}
PT=$(pick ptbench ptbench)
GB=$(pick gpu_build examples/gpu_build)
FP=$(pick filter_probe examples/filter_probe)
if [[ -z $PT || -z $GB || -z $FP ]]; then
  if command -v cargo >/dev/null; then
    say "building release binaries"
    (cd "$ROOT" && cargo build --release -p harness &&
      cargo build --release -p renderers --example gpu_build --example filter_probe)
    PT=$ROOT/target/release/ptbench GB=$ROOT/target/release/examples/gpu_build
    FP=$ROOT/target/release/examples/filter_probe
  else
    echo "error: no ptbench binary in $BIN or target/release and no cargo here: run 'bench/gpu/run.sh prepare' where cargo works and carry bench/gpu/bin" >&2
    exit 2
  fi
fi

# Vulkan: the loader (from carried .deb files where the machine lacks it) and, on an
# NVIDIA machine whose ICD sits outside the loader's search path, that ICD.
if ! ldconfig -p 2>/dev/null | grep -q 'libvulkan\.so\.1'; then
  if compgen -G "$ROOT/.gl/*.deb" >/dev/null; then
    say "no Vulkan loader: unpacking $ROOT/.gl/*.deb"
    for f in "$ROOT"/.gl/*.deb; do dpkg -x "$f" /; done
    ldconfig
  fi
fi
NV_ICD=/usr/local/nvidia/share/vulkan/icd.d/nvidia_icd.json
if [[ -z ${VK_DRIVER_FILES:-} && -f $NV_ICD ]] && ! compgen -G "/usr/share/vulkan/icd.d/nvidia*" >/dev/null \
  && ! compgen -G "/etc/vulkan/icd.d/nvidia*" >/dev/null; then
  export VK_DRIVER_FILES=$NV_ICD
fi
export XDG_RUNTIME_DIR=${XDG_RUNTIME_DIR:-$(mktemp -d)}
chmod 700 "$XDG_RUNTIME_DIR"

# The adapter: a clear failure where there is none (or only an emulated one).
WORK=$(mktemp -d)
probe=$WORK/probe.log
if ! "$PT" render --mesh prototype:200 --method poly2 --device gpu --size 8x6 --timing 1 \
  --out /dev/null >"$probe" 2>&1; then
  echo "error: no usable Vulkan adapter (ptbench render --device gpu failed):" >&2
  grep -v XDG_RUNTIME "$probe" >&2 || true
  echo "hint: 'ldconfig -p | grep libvulkan' must list the loader (carry .gl, see bench/gpu/README.md) and an ICD must exist (NVIDIA: VK_DRIVER_FILES=$NV_ICD)" >&2
  exit 3
fi
ADAPTER=$(sed -n 's/^gpu pass times (last frame, \(.*\)): fans.*/\1/p' "$probe")
EMULATED=0
grep -q "CPU emulation" "$probe" && EMULATED=1
say "adapter: $ADAPTER (emulated: $EMULATED)"
if [[ $EMULATED == 1 && $REQUIRE_GPU == 1 ]]; then
  echo "error: the only Vulkan adapter is a CPU emulation ($ADAPTER); its times are no GPU figures. Set REQUIRE_GPU=0 to measure it anyway, or make the GPU's ICD visible (NVIDIA: VK_DRIVER_FILES=$NV_ICD)" >&2
  exit 4
fi

COMMIT=${COMMIT:-$(git -C "$ROOT" rev-parse --short HEAD 2>/dev/null || echo unknown)}
CSV=$OUTDIR/gpu_fps.csv
{
  echo "# bench/gpu/run.sh: ptbench render --device gpu --timing $FRAMES --size $SIZE (orbit camera, centroid sort, f32 tables and framebuffer, screen-linear interpolation)"
  echo "# commit $COMMIT; adapter $ADAPTER; emulated $EMULATED; host $(uname -n), $(nproc) cores; $(date -u +%FT%TZ)"
  echo "mesh,tets,method,size,fan_path,frame_ms,fps,speed_of_light_ms,draw_pass_ms,draw_fps,fans_pass_ms,fans_wall_bound_ms,submit_to_readback_ms,fragments,near_clipped,table_build_s,status"
} >"$CSV"
LOGS=$WORK/logs
mkdir -p "$LOGS"
for mesh in $MESHES; do
  for method in $METHODS; do
    log=$LOGS/$mesh-$method.log
    say "$mesh $method"
    status=ok
    timeout "$STEP_TIMEOUT" "$PT" render --mesh "$mesh" --method "$method" --device gpu --size "$SIZE" \
      --timing "$FRAMES" --out /dev/null >"$log" 2>&1 || status=failed
    # Fields from ptbench render's report (see harness/src/render_cmd.rs).
    f() { sed -n "$1" "$log" | head -1; }
    tets=$(f 's/^tets \([0-9]*\): drawn.*/\1/p')
    near=$(f 's/.*cut by the near plane \([0-9]*\)).*/\1/p')
    frags=$(f 's/^triangles [0-9]*, fragments \([0-9]*\);.*/\1/p')
    build=$(f 's/.*: tables built in \([0-9.]*\) s.*/\1/p')
    frame=$(f 's/^timing over .*(median): [^ ]* \([0-9.]*\) ms.*/\1/p')
    sol=$(f 's/.*speed of light (constant integrand) \([0-9.]*\) ms.*/\1/p')
    draw=$(f 's/.*draw pass \([0-9.]*\) ms.*/\1/p')
    fans=$(f 's/.*fans by the compute pass \([0-9.]*\) ms.*/\1/p')
    path=compute
    if [[ -z $fans ]]; then
      fans=$(f 's/.*fans written on the CPU \([0-9.]*\) ms.*/\1/p')
      path=cpu
    fi
    # On an emulated adapter the note bounds the compute pass by the wall clock.
    fans_wall=$(f 's/.*minus the draw pass, \([0-9.]*\) ms, bounds.*/\1/p')
    submit=$(f 's/.*submit to readback \([0-9.]*\) ms.*/\1/p')
    fps=$(awk -v t="$frame" 'BEGIN { if (t > 0) printf "%.2f", 1000 / t }')
    dfps=$(awk -v t="$draw" 'BEGIN { if (t > 0) printf "%.2f", 1000 / t }')
    [[ -z $frame ]] && status=failed
    echo "$mesh,$tets,$method,$SIZE,$path,$frame,$fps,$sol,$draw,$dfps,$fans,$fans_wall,$submit,$frags,$near,$build,$status" >>"$CSV"
  done
done

say "GPU table build (renderers/examples/gpu_build.rs $BUILD_N $BUILD_K)"
BUILD=$OUTDIR/gpu_build.txt
timeout "$STEP_TIMEOUT" "$GB" "$BUILD_N" "$BUILD_K" >"$BUILD" 2>"$LOGS/gpu_build.err" || echo "gpu_build failed (see renders.log)" >>"$BUILD"

say "sampler filtering (renderers/examples/filter_probe.rs)"
PROBE=$OUTDIR/filter_probe.txt
timeout 60 "$FP" >"$PROBE" 2>"$LOGS/filter_probe.err" || echo "filter_probe failed (see renders.log)" >>"$PROBE"

# The summary: the fps table, the build table, the filtering probe.
MD=$OUTDIR/SUMMARY.md
{
  echo "# GPU renderer on $ADAPTER"
  echo
  echo "\`bench/gpu/run.sh\` at $COMMIT, $(date -u +%F), $SIZE, median of $FRAMES frames; emulated adapter: $EMULATED."
  echo "frame = one whole \`GpuRenderer::render\` (compute pass, draw pass, readback of the image), the sort excluded (done once, on the CPU);"
  echo "draw = the draw pass by GPU timestamps. The paper's blunt fin with poly2 at 1280×960: 3.18 fps (GeForce 4)."
  echo
  echo "| mesh | tets | method | fans | frame ms | fps | draw ms | draw fps | fans ms | fragments | status |"
  echo "| --- | ---: | --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | --- |"
  grep -v '^#' "$CSV" | tail -n +2 | awk -F, '{ printf "| %s | %s | %s | %s | %s | %s | %s | %s | %s | %s | %s |\n", $1, $2, $3, $5, $6, $7, $9, $10, $11, $14, $17 }'
  echo
  echo "## GPU table build (\`--build gpu\`) beside the CPU builds"
  echo
  echo '```'
  cat "$BUILD"
  echo '```'
  echo
  echo "## Hardware linear filtering against lavapipe's 8-bit rule (\`renderers::gpu::filter_probe\`)"
  echo
  echo '```'
  cat "$PROBE"
  echo '```'
} >"$MD"
# Every report in one file (a device machine sends back at most 8 files).
for f in "$probe" "$LOGS"/*; do
  echo "=== $(basename "$f")"
  grep -v XDG_RUNTIME "$f" || true
done >"$OUTDIR/renders.log"
rm -rf "$WORK"
cat "$MD"
say "done: $CSV, $MD, $BUILD, $PROBE, $OUTDIR/renders.log"
