#!/usr/bin/env bash
# Downloads the KITTI 2012 stereo / flow benchmark in its official layout:
#   <target>/{training,testing}/{image_0,image_1,colored_0,colored_1,disp_occ,disp_noc,...}/<id>_10.png
source "$(dirname "${BASH_SOURCE[0]}")/download_common.sh"

WITH_CALIB=0
BASE="${STEREO_DOWNLOAD_MIRROR:-https://s3.eu-central-1.amazonaws.com/avg-kitti}"  # env override: a mirror with the same file names

stereo_usage() {
  cat <<USAGE
Usage: $(basename "$0") [options] <target folder>

Downloads data_stereo_flow.zip (KITTI 2012, Geiger et al. CVPR 2012, about 2 GB) from
$BASE and extracts it into <target> (training/ and testing/).
KITTI asks users to register at cvlibs.net before downloading; do so first.

Options:
  --calib             also fetch data_stereo_flow_calib.zip (calib/<id>.txt)
$STEREO_COMMON_OPTIONS

Terms: Creative Commons BY-NC-SA 3.0, non-commercial research use only.
USAGE
}

stereo_parse_extra() {
  case "$1" in
    --calib) WITH_CALIB=1; STEREO_SHIFT=1 ;;
    *) return 1 ;;
  esac
}

stereo_parse_args "$@"
# KITTI publishes no checksums; see --checksums and <target>/SHA256SUMS.
ARCHIVES=("$BASE/data_stereo_flow.zip|.|")
[ "$WITH_CALIB" = 1 ] && ARCHIVES+=("$BASE/data_stereo_flow_calib.zip|.|")
stereo_confirm_license "KITTI: CC BY-NC-SA 3.0 (non-commercial); register at www.cvlibs.net and cite Geiger et al., CVPR 2012."
stereo_download_main
