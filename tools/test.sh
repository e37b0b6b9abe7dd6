#!/usr/bin/env bash
# Every test of the repository, on a fresh clone with nothing beside it (README's test command;
# .ci/run calls it). Installs what the tests need when it is missing: Debian's chromium and the
# browser test's npm packages (playwright-core). Reference values: tests/reference (Pinocchio's).
set -euo pipefail
cd "$(dirname "$0")/.."
# The URDFs of example-robot-data (pip, into a venv under target/; about 40 s the first time),
# which crates/model/tests/example_robot_data.rs compares with Pinocchio's values.
if robots=$(bash tools/example_robot_data.sh); then
  export FGDYN_EXAMPLE_ROBOT_DATA="$robots"
else
  echo "!!! tools/example_robot_data.sh failed: the example-robot-data test will be skipped (it fails under CI)" >&2
fi
# The Rust tests (unit, integration, doc tests) of every crate.
cargo test --workspace
# A short fuzz run (seconds; the long runs are `cargo run --release -p fgdyn-fuzz -- --iterations N`).
cargo run -q -p fgdyn-fuzz -- --iterations 3000 --seed 13 --fgdyn target/debug/fgdyn
# The copies of the lane executor and fill that the dispatcher does not pick on this CPU
# (simd::level, capped by FGDYN_SIMD): the batch and lane tests again on each.
for level in avx2 portable; do
  FGDYN_SIMD=$level cargo test -q -p fgdyn-elim --lib
  FGDYN_SIMD=$level cargo test -q -p fgdyn-dynamics --lib --test lanes --test reference
done
# The Python package (crates/python): `pip install .` into a virtual environment kept in
# target/pyvenv (made on the first run, with maturin, pytest, numpy, pin = Pinocchio and mypy;
# later runs rebuild incrementally), then its tests against tests/reference and Pinocchio, and
# mypy --strict on a script that uses the type stubs.
venv=target/pyvenv
[ -x "$venv/bin/python" ] || python3 -m venv "$venv"
"$venv/bin/python" -c "import maturin, pytest, numpy, pinocchio, mypy" 2>/dev/null ||
  "$venv/bin/pip" install -q "maturin>=1.9,<2" pytest numpy pin mypy
PATH="$PWD/$venv/bin:$PATH" "$venv/bin/pip" install -q --no-build-isolation --force-reinstall --no-deps .
"$venv/bin/python" -m pytest -q tests/python
"$venv/bin/python" -m mypy --strict tests/python/typed_usage.py
# End-to-end: report.html from the fgdyn that cargo test built, in headless chromium.
if ! command -v chromium >/dev/null; then
  sudo_=""; [ "$(id -u)" = 0 ] || sudo_="sudo"
  $sudo_ apt-get update -q && DEBIAN_FRONTEND=noninteractive $sudo_ apt-get install -y -q chromium
fi
[ -d tests/browser/node_modules/playwright-core ] || (cd tests/browser && npm ci --no-audit --no-fund)
node tests/browser/explain.test.mjs
