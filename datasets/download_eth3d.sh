#!/usr/bin/env bash
# Downloads the ETH3D low-res two-view stereo benchmark:
#   <target>/two_view_training/<scene>/{im0.png,im1.png,calib.txt,disp0GT.pfm,mask0nocc.png}
# (images and GT archives are extracted into the same folder; DiscoverScenes also accepts the
# GT in a separate two_view_training_gt/ next to it).
source "$(dirname "${BASH_SOURCE[0]}")/download_common.sh"

WITH_TEST=0
BASE="${STEREO_DOWNLOAD_MIRROR:-https://www.eth3d.net/data}"  # env override: a mirror with the same file names

stereo_usage() {
  cat <<USAGE
Usage: $(basename "$0") [options] <target folder>

Downloads two_view_training.7z and two_view_training_gt.7z (ETH3D, Schoeps et al. CVPR 2017)
from $BASE and extracts both into <target>/two_view_training/. Needs 7z (p7zip).

Options:
  --test              also fetch two_view_test.7z into <target>/two_view_test/
$STEREO_COMMON_OPTIONS

Terms: Creative Commons BY-NC-SA 4.0.
USAGE
}

stereo_parse_extra() {
  case "$1" in
    --test) WITH_TEST=1; STEREO_SHIFT=1 ;;
    *) return 1 ;;
  esac
}

stereo_parse_args "$@"
# ETH3D publishes no checksums; see --checksums and <target>/SHA256SUMS.
ARCHIVES=("$BASE/two_view_training.7z|two_view_training|" "$BASE/two_view_training_gt.7z|two_view_training|")
[ "$WITH_TEST" = 1 ] && ARCHIVES+=("$BASE/two_view_test.7z|two_view_test|")
stereo_confirm_license "ETH3D: CC BY-NC-SA 4.0; cite Schoeps et al., CVPR 2017."
stereo_download_main
