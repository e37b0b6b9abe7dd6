#!/usr/bin/env bash
# Installs the example-robot-data pip package (URDFs and meshes of ~40 robots, no Pinocchio)
# into a venv under target/ when it is not there yet, and prints its robots/ folder.
# Used by tools/test.sh and by crates/model/tests/example_robot_data.rs; the Pinocchio values
# those URDFs are compared with are tests/reference/example_robot_data.json
# (tools/erd_reference.py).
set -euo pipefail
cd "$(dirname "$0")/.."
venv=target/example-robot-data-venv
version=6.0.0
if [ ! -f "$venv/.installed-$version" ]; then
  rm -rf "$venv"
  python3 -m venv "$venv" >&2
  "$venv/bin/pip" install -q --disable-pip-version-check "example-robot-data==$version" >&2
  touch "$venv/.installed-$version"
fi
dir=$(ls -d "$venv"/lib/python3*/site-packages/cmeel.prefix/share/example-robot-data/robots)
echo "$(cd "$dir" && pwd)"
