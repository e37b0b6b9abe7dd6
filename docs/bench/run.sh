#!/usr/bin/env bash
# Regenerates docs/bench/*.json and scaling.svg (run from the workspace root, after
# `cargo build --release -p fgdyn-cli` and /work/shared/peers/pinocchio/build.sh).
set -euo pipefail
M=/work/shared/reference/models
for model in puma560_std ur5 panda talos_reduced; do
  for problem in inverse forward; do
    echo "== $model $problem" >&2
    taskset -c 1 target/release/fgdyn bench "$M/$model.urdf" --problem "$problem" \
      --vs-pinocchio target/peers/bench_pin --json > "docs/bench/${model}_${problem}.json"
  done
done
taskset -c 1 target/release/fgdyn bench --plot docs/bench/scaling.svg > docs/bench/scaling.txt
