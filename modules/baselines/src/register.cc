#include "stereo/baselines/baselines.h"

namespace stereo::baselines {

void RegisterBaselineStages(StageRegistry* registry) {
  registry->BeginModule("baselines");
  registry->Register<OpenCvSgbmStage, OpenCvSgbmOptions>(
      "opencv_sgbm", StageKind::kOptimization,
      "cv::StereoSGBM baseline (images -> disparity); range rounded up to a multiple of 16 internally");
}

}  // namespace stereo::baselines
