#!/usr/bin/env bash
# The README's classical speed table in one go: `stereo bench` (pipeline and cv::StereoSGBM 3WAY /
# HH in the same process and alternation) on KITTI 2015 000046 (D = 128; 2 threads, 1 thread,
# AVX2 only), Middlebury 2014 Motorcycle at quarter size (D = 70), that pair upscaled to
# 1500x1000 (D = 256) and 2964x2000 (D = 512) with and without a memory budget (bounded fused
# kernel), and the adcensus preset at KITTI size (also AVX2 only).
#
# usage: tools/bench_classical_speed.sh [--stereo build/bin/stereo] [--data ../shared/data] [--quick]
#   --quick: fewer runs, and no 2964x2000 rows (MODE_HH alone takes about a minute there)
# Needs the shared data (KITTI 2015 and Middlebury 2014 trainingQ in their official layouts) and
# Python 3 with Pillow for the upscaled pairs (written once to ${TMPDIR:-/tmp}/stereo_bench_big).
set -euo pipefail
cd "$(dirname "$0")/.."
stereo=build/bin/stereo
data=../shared/data
quick=0
while [[ $# -gt 0 ]]; do
  case "$1" in
    --stereo) stereo="$2"; shift 2 ;;
    --data) data="$2"; shift 2 ;;
    --quick) quick=1; shift ;;
    -h|--help) sed -n '2,11p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) echo "error: unknown argument '$1' (see --help)" >&2; exit 2 ;;
  esac
done
[[ -x "$stereo" ]] || { echo "error: $stereo not found: build first (tools/setup.sh) or pass --stereo" >&2; exit 2; }
kitti="$data/kitti2015/training"
moto="$data/middlebury2014/trainingQ/Motorcycle"
for f in "$kitti/image_2/000046_10.png" "$kitti/image_3/000046_10.png" "$moto/im0.png" "$moto/im1.png"; do
  [[ -f "$f" ]] || { echo "error: $f is missing (--data names the shared data folder)" >&2; exit 2; }
done
big="${TMPDIR:-/tmp}/stereo_bench_big"
mkdir -p "$big"
if [[ ! -f "$big/im1_2964.png" ]]; then
  /usr/bin/python3 - "$moto" "$big" <<'EOF' || { echo "error: upscaling needs Python 3 with Pillow (apt-get install python3-pil)" >&2; exit 2; }
import sys
from PIL import Image
src, dst = sys.argv[1], sys.argv[2]
for name in ("im0", "im1"):
    image = Image.open(f"{src}/{name}.png").convert("RGB")
    for w, h in ((1500, 1000), (2964, 2000)):
        image.resize((w, h), Image.BICUBIC).save(f"{dst}/{name}_{w}.png")
EOF
fi
runs=9; few=3
[[ $quick == 1 ]] && runs=3 && few=1
chain="census > sgm(paths=8) > wta(right=true) > lr_check"
row() {  # title, then stereo bench arguments
  local title="$1"; shift
  echo; echo "## $title"; echo "\$ stereo bench $*"
  "$stereo" bench "$@"
}
echo "machine: $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //'), $(nproc) cores," \
     "$(grep -qw avx512bw /proc/cpuinfo && echo AVX-512 || echo AVX2 only); load: $(cut -d' ' -f1-3 /proc/loadavg)"
# A running DAMON page-out scheme (e.g. on cloud VMs) slowed the large rows by up to ~20 % and
# cut the measured copy bandwidth by ~40 % on the README's machine: say so next to the figures.
damon_on=0
for state in /sys/kernel/mm/damon/admin/kdamonds/*/state; do
  [[ -r "$state" && "$(cat "$state")" == on ]] && damon_on=1
done
[[ $damon_on == 1 ]] && echo "note: a DAMON kdamond is running (/sys/kernel/mm/damon/admin/kdamonds/*/state);"                              "its page-out scheme slows runs with large idle buffers"
K=("$kitti/image_2/000046_10.png" "$kitti/image_3/000046_10.png")
row "KITTI 1242x375, D = 128, 2 threads" "${K[@]}" -p "$chain" --max-disp 128 --runs $runs --threads 2
row "KITTI, 1 thread" "${K[@]}" -p "$chain" --max-disp 128 --runs $runs --threads 1
STEREO_SIMD=avx2 row "KITTI, 2 threads, STEREO_SIMD=avx2" "${K[@]}" -p "$chain" --max-disp 128 --runs $few --threads 2
row "Middlebury-Q Motorcycle 741x497, D = 70" "$moto/im0.png" "$moto/im1.png" -p "$chain" --max-disp 70 --runs $few
row "1500x1000, D = 256" "$big/im0_1500.png" "$big/im1_1500.png" -p "$chain" --max-disp 256 --runs $few
row "1500x1000, D = 256, --max-memory 200M (bounded fused kernel)" "$big/im0_1500.png" "$big/im1_1500.png" \
  -p "$chain" --max-disp 256 --runs $few --no-staged --max-memory 200M
if [[ $quick == 0 ]]; then
  row "2964x2000, D = 512" "$big/im0_2964.png" "$big/im1_2964.png" -p "$chain" --max-disp 512 --runs 1 --no-staged
  row "2964x2000, D = 512, --max-memory 1G (bounded fused kernel)" "$big/im0_2964.png" "$big/im1_2964.png" \
    -p "$chain" --max-disp 512 --runs 1 --no-staged --no-baseline --max-memory 1G
fi
row "adcensus preset, KITTI, 2 threads" "${K[@]}" -p adcensus --max-disp 128 --runs $few
STEREO_SIMD=avx2 row "adcensus preset, KITTI, 2 threads, STEREO_SIMD=avx2" "${K[@]}" -p adcensus --max-disp 128 --runs $few
