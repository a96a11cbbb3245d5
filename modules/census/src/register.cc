#include "stereo/census/census.h"

namespace stereo::census {

void RegisterCensusStages(StageRegistry* registry) {
  registry->Register<AdCostStage, AdOptions>(
      "ad", StageKind::kCost, "absolute intensity difference (mean over colour channels), optionally truncated; float32");
  registry->Register<BtCostStage, BtOptions>(
      "bt", StageKind::kCost, "Birchfield-Tomasi sampling-insensitive dissimilarity (mean over channels); float32");
  registry->Register<GradCostStage, GradOptions>(
      "grad", StageKind::kCost, "gradient difference cost, optionally mixed with AD; float32");
  registry->Register<CensusCostStage, CensusOptions>(
      "census", StageKind::kCost, "Census transform (odd window up to 9x9) + Hamming distance; uint8");
  registry->Register<CsCensusCostStage, CsCensusOptions>(
      "cs_census", StageKind::kCost, "center-symmetric Census + Hamming distance; uint8");
  registry->Register<AdCensusCostStage, AdCensusOptions>(
      "adcensus", StageKind::kCost, "AD-Census (Mei et al. 2011): exp-normalised AD + Census; float32");
  registry->Register<OpenCvSgbmStage, OpenCvSgbmOptions>(
      "opencv_sgbm", StageKind::kOptimization,
      "cv::StereoSGBM baseline (images -> disparity); range rounded up to a multiple of 16 internally");
}

}  // namespace stereo::census
