#!/usr/bin/env bash
# The portable build (-DSTEREO_NATIVE=OFF, what `cmake --install` packages) on CPUs this machine
# is not, under qemu-user's emulation: an AMD EPYC (Zen 1: AVX2, no AVX-512), a Nehalem (SSE4.2 and
# POPCNT, no AVX) and the x86-64 baseline (qemu64: SSE3, no SSSE3 or POPCNT). On each, `stereo bench` must report
# the kernel level the runtime dispatch is expected to pick there, and every preset that needs no
# weights file must run on the bundled sample pair and give the same disparities, bit for bit, as
# the same binary on this CPU with STEREO_SIMD forced to that level. An instruction the emulated CPU
# lacks stops the run with SIGILL, so a pass shows that no AVX-512 (resp. AVX2, SSE4) instruction
# lies on the paths those CPUs take -- what the machines of this kind without AVX-512 run, checked
# here without one. (qemu 7.2's emulator has AVX2 but no AVX-512; its speed says nothing.)
#
# usage: tools/check_emulated_cpus.sh [--stereo build-portable/bin/stereo] [--quick]
#   --quick: the classical presets only (the learned ones take ~1-2 min each under emulation)
# Needs qemu-user (apt-get install qemu-user); exits 2 with a message when it is missing.
set -euo pipefail
cd "$(dirname "$0")/.."
stereo=build-portable/bin/stereo
quick=0
while [[ $# -gt 0 ]]; do
  case "$1" in
    --stereo) stereo="$2"; shift 2 ;;
    --quick) quick=1; shift ;;
    -h|--help) sed -n '2,14p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) echo "error: unknown argument '$1' (see --help)" >&2; exit 2 ;;
  esac
done
qemu=$(command -v qemu-x86_64 || true)
[[ -n "$qemu" ]] || { echo "error: qemu-x86_64 not found (apt-get install qemu-user)" >&2; exit 2; }
[[ -x "$stereo" ]] || { echo "error: $stereo not found: configure a portable build (-DSTEREO_NATIVE=OFF) and build its stereo target" >&2; exit 2; }

sample=(datasets/sample/tsukuba/imL.png datasets/sample/tsukuba/imR.png)
classical=(sad sgm adcensus lsp lsp_census)
learned=(sgm+csr sgm+dsr hybrid)
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

# The kernel level `stereo bench` reports, run as "$@", or "exit N" where it fails.
kernels_of() {
  local out rc=0
  out=$("$@" bench "${sample[@]}" -p sad --runs 1 --no-baseline --no-staged 2>/dev/null) || rc=$?
  if (( rc != 0 )); then
    echo "exit $rc$( (( rc == 132 )) && echo ', SIGILL: an instruction this CPU lacks')"
    return
  fi
  sed -n 's/.*kernels \([a-z0-9]*\).*/\1/p' <<<"$out" | head -1
}

# OpenCV dispatches its own kernels by CPUID too (cvtColor's float gray conversion with FMA differs
# in the last bit from its SSE form), so the run on this CPU disables in OpenCV what the emulated
# CPU lacks (OPENCV_CPU_DISABLE; unknown names only warn).
opencv_avx512="AVX512F,AVX512BW,AVX512CD,AVX512DQ,AVX512IFMA,AVX512VBMI,AVX512VL,AVX512VBMI2,AVX512VNNI"
opencv_avx512+=",AVX512BITALG,AVX512VPOPCNTDQ,AVX512-SKX,AVX512-COMMON,AVX512-CNL,AVX512-CLX,AVX512-ICL"
opencv_avx="FP16,AVX,AVX2,FMA3"
opencv_sse4="SSSE3,SSE4.1,SSE4.2,POPCNT"

failures=0
# model, the level its CPUID gives, what OpenCV must not use here, the presets run there
check_cpu() {
  local model=$1 level=$2 opencv_off=$3; shift 3
  local got
  got=$(kernels_of "$qemu" -cpu "$model" "$stereo")
  if [[ "$got" != "$level" ]]; then
    echo "FAIL -cpu $model: stereo bench reports kernels '${got:-none}', expected $level" >&2
    failures=$((failures + 1))
    return
  fi
  for preset in "$@"; do
    local start=$SECONDS rc=0
    "$qemu" -cpu "$model" "$stereo" match "${sample[@]}" -p "$preset" -o "$work/emulated.pfm" \
      >"$work/emulated.log" 2>&1 || rc=$?
    if (( rc != 0 )); then
      local why="exit code $rc"
      (( rc == 132 )) && why="SIGILL: an instruction this CPU lacks"
      echo "FAIL -cpu $model -p $preset: $why; its output:" >&2
      grep -v "TCG doesn't support" "$work/emulated.log" | tail -5 >&2
      failures=$((failures + 1))
      continue
    fi
    OPENCV_CPU_DISABLE=$opencv_off STEREO_SIMD=$level "$stereo" match "${sample[@]}" -p "$preset" -o "$work/host.pfm" >/dev/null 2>&1
    if cmp -s "$work/emulated.pfm" "$work/host.pfm"; then
      echo "-- -cpu $model ($level) -p $preset: same disparities as STEREO_SIMD=$level here ($((SECONDS - start)) s)"
    else
      echo "FAIL -cpu $model -p $preset: disparities differ from STEREO_SIMD=$level on this CPU" >&2
      failures=$((failures + 1))
    fi
  done
}

presets=("${classical[@]}")
(( quick )) || presets+=("${learned[@]}")
check_cpu EPYC avx2 "$opencv_avx512" "${presets[@]}"
check_cpu Nehalem scalar "$opencv_avx512,$opencv_avx" "${presets[@]}"
check_cpu qemu64 scalar "$opencv_avx512,$opencv_avx,$opencv_sse4" sgm adcensus

if (( failures )); then
  echo "== emulated CPUs: $failures check(s) failed" >&2
  exit 1
fi
echo "== emulated CPUs: every check passed"
