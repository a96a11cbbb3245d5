#!/usr/bin/env bash
# Downloads the Middlebury 2014 stereo evaluation set (MiddEval3) in its official layout:
#   <target>/MiddEval3/{trainingQ,testQ}/<scene>/{im0.png,im1.png,calib.txt,disp0GT.pfm,mask0nocc.png}
source "$(dirname "${BASH_SOURCE[0]}")/download_common.sh"

SIZE=Q
WITH_RIGHT_GT=0
WITH_GT=1
BASE="${STEREO_DOWNLOAD_MIRROR:-https://vision.middlebury.edu/stereo/submit3/zip}"  # env override: a mirror with the same file names

stereo_usage() {
  cat <<USAGE
Usage: $(basename "$0") [options] <target folder>

Downloads MiddEval3 (Middlebury 2014 evaluation v3, Scharstein et al. GCPR 2014) from
$BASE into <target>/MiddEval3/ (training and test scenes; GT for training).

Options:
  --size Q|H|F        resolution: Q quarter (~750 px wide, default), H half, F full
  --right-gt          also fetch the right-view GT (disp1GT.pfm, mask1nocc.png)
  --no-gt             images and calib.txt only
$STEREO_COMMON_OPTIONS

Terms: research use; cite Scharstein et al., GCPR 2014 (vision.middlebury.edu/stereo/data).
USAGE
}

stereo_parse_extra() {
  case "$1" in
    --size)
      [ $# -ge 2 ] || stereo_usage_error "--size needs Q, H or F"
      case "$2" in Q|H|F) SIZE="$2" ;; *) stereo_usage_error "--size must be Q, H or F, got '$2'" ;; esac
      STEREO_SHIFT=2 ;;
    --right-gt) WITH_RIGHT_GT=1; STEREO_SHIFT=1 ;;
    --no-gt) WITH_GT=0; STEREO_SHIFT=1 ;;
    *) return 1 ;;
  esac
}

stereo_parse_args "$@"
# No official checksums are published; see --checksums and <target>/SHA256SUMS.
ARCHIVES=("$BASE/MiddEval3-data-$SIZE.zip|.|")
[ "$WITH_GT" = 1 ] && ARCHIVES+=("$BASE/MiddEval3-GT0-$SIZE.zip|.|")
[ "$WITH_GT" = 1 ] && [ "$WITH_RIGHT_GT" = 1 ] && ARCHIVES+=("$BASE/MiddEval3-GT1-$SIZE.zip|.|")
stereo_confirm_license "Middlebury stereo data: free for research use; please cite Scharstein et al., GCPR 2014."
stereo_download_main
