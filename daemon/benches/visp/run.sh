#!/bin/sh
# Builds and runs ViSP's side of the control-step comparison (BENCHMARKS.md,
# "Computation"): Debian's ViSP 3.5 (`apt-get install libvisp-vs-dev
# libvisp-robot-dev`; headers in the multiarch include directory), -O2.
# Usage: daemon/benches/visp/run.sh   (prints a Markdown table, µs)
set -eu
here=$(cd "$(dirname "$0")" && pwd)
out=${TMPDIR:-/tmp}/servod-visp-bench
if ! echo '#include <visp3/vs/vpServo.h>' | g++ -x c++ -fsyntax-only - 2>/dev/null; then
    echo "ViSP headers not found: apt-get install libvisp-vs-dev libvisp-robot-dev" >&2
    exit 2
fi
g++ -O2 -std=c++17 -o "$out" "$here/control_law.cpp" \
    -lvisp_vs -lvisp_visual_features -lvisp_robot -lvisp_core
exec nice -n -10 "$out"
