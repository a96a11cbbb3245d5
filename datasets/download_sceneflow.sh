#!/usr/bin/env bash
# Downloads the Freiburg SceneFlow datasets (FlyingThings3D, Monkaa, Driving) in the official
# layout: <target>/<Subset>/frames_cleanpass/.../left|right/<f>.png and
# <target>/<Subset>/disparity/.../left|right/<f>.pfm.
source "$(dirname "${BASH_SOURCE[0]}")/download_common.sh"

SUBSETS=()
PASS=cleanpass
WITH_GT=1
BASE="${STEREO_DOWNLOAD_MIRROR:-https://lmb.informatik.uni-freiburg.de/data/SceneFlowDatasets_CVPR16/Release_april16/data}"  # env override: a mirror with the same file names

stereo_usage() {
  cat <<USAGE
Usage: $(basename "$0") [options] <target folder>

Downloads SceneFlow (Mayer et al. CVPR 2016) from $BASE.
Sizes are large: FlyingThings3D cleanpass images ~40 GB plus ~90 GB of disparity (bz2);
Monkaa ~10 + 30 GB; Driving ~6 + 10 GB.

Options:
  --subset NAME       flyingthings3d, monkaa or driving; repeatable (default: flyingthings3d)
  --pass clean|final  rendering pass of the images (default: clean)
  --no-gt             images only
$STEREO_COMMON_OPTIONS

Terms: research purposes only; cite Mayer et al., CVPR 2016.
USAGE
}

stereo_parse_extra() {
  case "$1" in
    --subset)
      [ $# -ge 2 ] || stereo_usage_error "--subset needs flyingthings3d, monkaa or driving"
      case "$2" in flyingthings3d|monkaa|driving) SUBSETS+=("$2") ;;
        *) stereo_usage_error "--subset must be flyingthings3d, monkaa or driving, got '$2'" ;; esac
      STEREO_SHIFT=2 ;;
    --pass)
      [ $# -ge 2 ] || stereo_usage_error "--pass needs clean or final"
      case "$2" in clean|final) PASS="${2}pass" ;; *) stereo_usage_error "--pass must be clean or final, got '$2'" ;; esac
      STEREO_SHIFT=2 ;;
    --no-gt) WITH_GT=0; STEREO_SHIFT=1 ;;
    *) return 1 ;;
  esac
}

stereo_parse_args "$@"
[ "${#SUBSETS[@]}" -gt 0 ] || SUBSETS=(flyingthings3d)
ARCHIVES=()
for subset in "${SUBSETS[@]}"; do
  case "$subset" in
    flyingthings3d) folder=FlyingThings3D ;;
    monkaa) folder=Monkaa ;;
    driving) folder=Driving ;;
  esac
  # The site lists no checksums we could verify offline; see --checksums and SHA256SUMS.
  ARCHIVES+=("$BASE/$folder/raw_data/${subset}__frames_${PASS}.tar|$folder|")
  [ "$WITH_GT" = 1 ] && ARCHIVES+=("$BASE/$folder/derived_data/${subset}__disparity.tar.bz2|$folder|")
done
stereo_confirm_license "SceneFlow: for research purposes only; cite Mayer et al., CVPR 2016."
stereo_download_main
