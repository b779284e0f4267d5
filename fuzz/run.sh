#!/usr/bin/env bash
# Runs every fuzz target (or the TARGETs named) for SECONDS (default 600) each, JOBS at a time
# (default 2), seeded with the repository's own files: `fuzz/run.sh [SECONDS] [JOBS] [TARGET...]`. Needs the nightly toolchain
# and cargo-fuzz (`cargo install cargo-fuzz`). A crash is written to fuzz/artifacts/TARGET/; the run
# ends with a line per target: its executions and whether it crashed.
set -uo pipefail
cd "$(dirname "$0")"
seconds=${1:-600}
jobs=${2:-2}
shift 2 2>/dev/null || shift $#
only="$*"
root=..
declare -A seeds=(
  [mesh_obj]="$root/tests/data/formats/shape.obj"
  [mesh_ply]="$root/tests/data/formats/shape_ascii.ply $root/tests/data/formats/shape_le.ply $root/tests/data/formats/shape_be.ply"
  [mesh_off]="$root/tests/data/formats/shape.off $root/tests/data/peer/hemisphere.off"
  [mesh_stl]="$root/tests/data/formats/shape_ascii.stl $root/tests/data/formats/shape_binary.stl"
  [mesh_gltf]="$root/tests/data/formats/shape.gltf"
  [mesh_glb]="$root/tests/data/formats/shape.glb"
  [points_xyz]="$(ls $root/tests/data/peer/*.xyz 2>/dev/null | head -3 | tr '\n' ' ')"
  [union_model]="$root/crates/union/models/union.onnx"
  [localize_model]="$root/crates/localize/models/localize.safetensors"
  [body_decoder]="$root/crates/reconstruct/models/body_decoder.safetensors"
  [spectrum_json]="seeds/spectrum_json/made/*.json"
  [index_file]="seeds/index_file/made/*.db"
)
# Seeds the repository does not hold as files, made by the release binary when it is built: spectrum
# JSON records (one, an array, a cloud's) and a small index.
bin=$root/target/release/specunion
if [ -x "$bin" ]; then
  mkdir -p seeds/spectrum_json/made seeds/index_file/made
  "$bin" spectrum -q --format json $root/tests/data/peer/disk.off > seeds/spectrum_json/made/one.json
  "$bin" spectrum -q --format json $root/tests/data/peer/disk.off $root/tests/data/peer/hemisphere.off > seeds/spectrum_json/made/two.json
  "$bin" spectrum -q --format json $root/tests/data/peer/robust_cloud.xyz > seeds/spectrum_json/made/cloud.json
  rm -f seeds/index_file/made/a.db
  "$bin" index add -q --db seeds/index_file/made/a.db -k 20 $root/tests/data/peer/disk.off $root/tests/data/peer/icosphere.off > /dev/null
fi
cargo +nightly fuzz build -O >/dev/null || exit 1
run() {
  local target=$1
  mkdir -p corpus/$target seeds/$target
  for f in ${seeds[$target]}; do [ -f "$f" ] && cp "$f" seeds/$target/; done
  local max=131072
  case $target in *_model|body_decoder) max=8000000;; index_file) max=1048576;; esac
  cargo +nightly fuzz run -O $target corpus/$target seeds/$target -- \
    -max_total_time=$seconds -max_len=$max -rss_limit_mb=4096 -timeout=20 \
    > logs/$target.log 2>&1
  local rc=$?
  echo "$target: rc $rc, $(grep -o 'Done [0-9]* runs' logs/$target.log | tail -1)"
}
mkdir -p logs
export -f run
export seconds
for t in ${only:-${!seeds[@]}}; do echo "$t"; done | sort | xargs -P "$jobs" -I{} bash -c "$(declare -p seeds); run {}"
