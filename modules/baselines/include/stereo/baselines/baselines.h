// stereo::baselines -- other libraries' matchers wrapped as stages, the peers that benchmarks and
// accuracy tables measure the toolkit against: opencv_sgbm (cv::StereoSGBM, opencv_sgbm.h).
#pragma once

#include "stereo/baselines/opencv_sgbm.h"
#include "stereo/core/registry.h"

namespace stereo::baselines {

// Registers opencv_sgbm (kOptimization; module "baselines").
void RegisterBaselineStages(StageRegistry* registry);

}  // namespace stereo::baselines
