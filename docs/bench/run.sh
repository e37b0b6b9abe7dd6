#!/usr/bin/env bash
# Regenerates docs/bench/*.json and scaling.svg (run from the workspace root, after
# `cargo build --release -p fgdyn-cli` and `bash tools/pinocchio/build.sh`).
set -euo pipefail
M=tests/reference/models
{ date -u '+%Y-%m-%d %H:%M UTC'; uptime; } > docs/bench/run_info.txt
for model in puma560_std ur5 panda talos_reduced; do
  for problem in inverse forward; do
    echo "== $model $problem" >&2
    taskset -c 1 target/release/fgdyn bench "$M/$model.urdf" --problem "$problem" --rounds 3 \
      --threads 1 --vs-pinocchio target/peers/bench_pin --json > "docs/bench/${model}_${problem}.json"
  done
done
taskset -c 1 target/release/fgdyn bench --plot docs/bench/scaling.svg > docs/bench/scaling.txt
# Batch throughput (lanes, 1 and 2 threads, both cores) against Pinocchio's single call (the
# pinned one-core batch rows are in the JSON files above).
for spec in "puma560_std inverse rnea" "puma560_std forward aba" "ur5 inverse rnea" "ur5 forward aba" \
  "panda inverse rnea" "panda forward aba" "talos_reduced inverse rnea" "talos_reduced forward aba"; do
  set -- $spec
  echo "\$ taskset -c 0,1 fgdyn bench $M/$1.urdf --problem $2 --orderings $3 --threads 2 --rounds 3 --vs-pinocchio target/peers/bench_pin"
  taskset -c 0,1 target/release/fgdyn bench "$M/$1.urdf" --problem "$2" --orderings "$3" --threads 2 \
    --rounds 3 --vs-pinocchio target/peers/bench_pin
  echo
done > docs/bench/threads.txt
# cargo bench: criterion benches of the classical algorithms and of the graph solves per
# ordering (bencher format: median ns per call), and the batch bench (ns per state).
cargo bench -q -p fgdyn-classic -p fgdyn-dynamics --no-run 2>/dev/null
{
  echo "\$ taskset -c 1 cargo bench -p fgdyn-classic --bench classic -- --output-format bencher"
  taskset -c 1 cargo bench -q -p fgdyn-classic --bench classic -- --output-format bencher 2>/dev/null | grep '^test '
  echo "\$ taskset -c 1 cargo bench -p fgdyn-dynamics --bench graph -- --output-format bencher"
  taskset -c 1 cargo bench -q -p fgdyn-dynamics --bench graph -- --output-format bencher 2>/dev/null | grep '^test '
  echo "\$ taskset -c 0,1 cargo bench -p fgdyn-dynamics --bench batch"
  taskset -c 0,1 cargo bench -q -p fgdyn-dynamics --bench batch 2>/dev/null
} > docs/bench/cargo_bench.txt
# The tables: docs/bench/README.md and README.md's performance section.
python3 docs/bench/make_readme.py
