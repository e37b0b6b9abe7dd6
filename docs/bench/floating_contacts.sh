#!/usr/bin/env bash
# Floating base and rigid contacts against Pinocchio (docs/bench/floating_contacts.md), from the
# workspace root after `cargo build --release -p fgdyn-cli` and `bash tools/pinocchio/build.sh`:
# free-flyer inverse (rnea) and forward (aba) dynamics, and forward dynamics with contacts
# (Pinocchio's constraintDynamics), pinned to one core. Writes docs/bench/floating_contacts.txt.
set -euo pipefail
M=tests/reference/models
C=docs/bench/contacts
run() {
  echo "\$ taskset -c 1 fgdyn bench $*"
  taskset -c 1 target/release/fgdyn bench "$@" --floating-base --rounds 3 --reps 20 \
    --vs-pinocchio target/peers/bench_pin | grep -E '^(graph|pinocchio +(rnea|aba|constraintDynamics) |ours|check)'
  echo
}
{
  date -u '+%Y-%m-%d %H:%M UTC'; uptime; grep -m1 'model name' /proc/cpuinfo
  grep -qw avx512f /proc/cpuinfo && echo "AVX-512: yes" || echo "AVX-512: no (AVX2)"
  echo
  for model in solo12 g1_29dof; do
    run "$M/$model.urdf" --problem inverse --orderings rnea,aba
    run "$M/$model.urdf" --problem forward --orderings rnea,aba
  done
  run "$M/solo12.urdf" --contacts "$C/solo12_feet.json" --problem forward --orderings rnea,crba,aba
  run "$M/g1_29dof.urdf" --contacts "$C/g1_ankles.json" --problem forward --orderings rnea,crba,aba
} > docs/bench/floating_contacts.txt
