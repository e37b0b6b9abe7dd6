#!/usr/bin/env bash
# Builds fgdyn's Pinocchio timing harness (tools/pinocchio/bench_pin.cpp) against the pip wheel
# pin==4.1.0 (its headers and shared libraries, installed into a venv under OUT):
#   bash tools/pinocchio/build.sh [OUT]          # OUT defaults to target/peers
#   OUT/bench_pin [--ff] [--contacts LINK:point,..] [--reps R] MODEL.urdf
# `fgdyn bench MODEL --vs-pinocchio target/peers/bench_pin` runs it beside our own timings.
# Needs python3 (with venv), g++ and the package index (pip); about 2 minutes.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
out=${1:-target/peers}
mkdir -p "$out"
out=$(cd "$out" && pwd)
venv="$out/venv"
if [ ! -x "$venv/bin/python" ] || ! "$venv/bin/python" -c 'import pinocchio' 2>/dev/null; then
  python3 -m venv "$venv"
  "$venv/bin/pip" install -q pin==4.1.0 cmeel-eigen==3.4.1 cmeel-urdfdom-headers==3.0.0
fi
# The wheel's dependencies are cmeel packages: headers and libraries under site-packages/cmeel.prefix.
prefix=$("$venv/bin/python" -c 'import glob, os, sys; print(glob.glob(os.path.join(sys.prefix, "lib", "python3*", "site-packages", "cmeel.prefix"))[0])')
[ -d "$prefix/include/pinocchio" ] || { echo "build.sh: no Pinocchio headers under $prefix" >&2; exit 1; }
inc=(-I"$prefix/include" -I"$prefix/include/eigen3" -I"$prefix/include/urdfdom_headers" -I"$prefix/include/urdfdom")
# Pinocchio's compile definitions for the wheel's build (boost MPL/fusion limits, urdfdom 3).
defs=(-DNDEBUG -DPINOCCHIO_WITH_URDFDOM -DPINOCCHIO_URDFDOM_HEADERS_MAJOR_VERSION=3
  -DPINOCCHIO_URDFDOM_HEADERS_MINOR_VERSION=0 -DPINOCCHIO_URDFDOM_HEADERS_PATCH_VERSION=0
  -DBOOST_MPL_LIMIT_LIST_SIZE=30 -DBOOST_MPL_LIMIT_VECTOR_SIZE=30 -DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS
  -DBOOST_FUSION_INVOKE_MAX_ARITY=12 -DPINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION)
g++ -std=c++17 -O3 -Wno-deprecated-declarations "${defs[@]}" "${inc[@]}" "$here/bench_pin.cpp" -o "$out/bench_pin" \
  -L"$prefix/lib" -Wl,-rpath,"$prefix/lib" -lpinocchio_parsers -lpinocchio_default -lurdfdom_model \
  -lconsole_bridge -ltinyxml2 -lboost_filesystem -lboost_serialization
echo "built $out/bench_pin"
