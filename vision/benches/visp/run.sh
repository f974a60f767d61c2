#!/bin/sh
# Builds and runs ViSP's side of the detector comparison (BENCHMARKS.md,
# "Camera"): Debian's ViSP 3.5 (`apt-get install libvisp-detection-dev
# libopencv-dev`; ViSP's I/O headers include OpenCV's), -O2, on the frames
# written by `cargo run --release -p vision --example bench_detect -- DIR`.
# Usage: vision/benches/visp/run.sh DIR [REPS] [DECIMATE]   (Markdown table)
set -eu
here=$(cd "$(dirname "$0")" && pwd)
out=${TMPDIR:-/tmp}/servod-visp-detect
if ! echo '#include <visp3/detection/vpDetectorAprilTag.h>' | g++ -x c++ -fsyntax-only - 2>/dev/null; then
    echo "ViSP headers not found: apt-get install libvisp-detection-dev libopencv-dev" >&2
    exit 2
fi
g++ -O2 -std=c++17 -o "$out" "$here/detect.cpp" \
    $(pkg-config --cflags opencv4 2>/dev/null || true) \
    -lvisp_detection -lvisp_io -lvisp_core
exec "$out" "$@"
