#!/usr/bin/env bash
# One-command set-up on a fresh Debian 12 machine: installs the Debian packages, builds the
# toolkit in ./build, and runs `stereo match` on the bundled Middlebury tsukuba pair, writing
#   out/tsukuba_disparity.pfm   (left disparity, Middlebury PFM, INF = invalid)
#   out/tsukuba_color.png       (colour-coded disparity)
# Usage: tools/setup.sh [--no-install]     (--no-install skips apt-get)
set -euo pipefail
cd "$(dirname "$0")/.."

PACKAGES=(build-essential cmake ccache pkg-config libopencv-dev libeigen3-dev libtbb-dev
          libgtest-dev libopenmpi-dev openmpi-bin
          python3-dev pybind11-dev python3-numpy python3-matplotlib)  # the Python bindings (optional)

if [[ "${1:-}" != "--no-install" ]]; then
  missing=()
  for p in "${PACKAGES[@]}"; do
    dpkg -s "$p" >/dev/null 2>&1 || missing+=("$p")
  done
  if (( ${#missing[@]} )); then
    SUDO=""
    [[ $(id -u) -ne 0 ]] && SUDO="sudo"
    echo "== installing: ${missing[*]}"
    $SUDO apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
  fi
fi

echo "== building (build/, Release, -O2)"
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release
cmake --build build -j"$(nproc)"

echo "== stereo match on the bundled sample (datasets/sample/tsukuba)"
mkdir -p out
./build/bin/stereo match datasets/sample/tsukuba/imL.png datasets/sample/tsukuba/imR.png \
  --max-disp 16 -o out/tsukuba_disparity.pfm --color out/tsukuba_color.png
./build/bin/stereo viz out/tsukuba_disparity.pfm --gt datasets/sample/tsukuba/groundtruth.png \
  --png-scale 16 -o out/tsukuba_viz.png --error-map out/tsukuba_error.png
echo "== done: see out/tsukuba_color.png"
