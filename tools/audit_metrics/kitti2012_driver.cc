// Audit driver (ours) around the KITTI 2012 stereo devkit's own scoring functions. It is compiled
// by tools/audit_metrics.py together with a public copy of the devkit (never committed):
//   g++ -I<devkit>/cpp -DKITTI_DEVKIT_SOURCE='"<devkit>/cpp/evaluate_stereo.cpp"' kitti2012_driver.cc -lpng
// and prints, for one submitted disparity PNG, the devkit's figures as one JSON object:
//   kitti2012_driver EST.png GT_OCC.png GT_NOC.png|- [IPOL_OUT.png]
// "occ_out"/"noc_out": disparityErrorsOutlier (Out-1..5: all pixels, estimated pixels; density),
// "occ_avg"/"noc_avg": disparityErrorsAverage (all pixels, estimated pixels). Fractions, not %.
// IPOL_OUT.png: the devkit's interpolated map, written with its own writer (values stay exact:
// they are copies of 1/256-step PNG values), so the audit can see which errors sit at a threshold.
#include <cstdio>
#include <string>
#include <vector>

// The devkit's evaluate_stereo.cpp has its own main() (the server's batch evaluation).
#define main kitti_devkit_main
#include KITTI_DEVKIT_SOURCE
#undef main

namespace {

void PrintArray(const char* key, const std::vector<float>& values, bool last) {
  std::printf("\"%s\": [", key);
  for (size_t i = 0; i < values.size(); ++i) std::printf("%s%.9g", i ? ", " : "", values[i]);
  std::printf("]%s", last ? "" : ", ");
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 4 && argc != 5) {
    std::fprintf(stderr, "usage: %s EST.png GT_OCC.png GT_NOC.png|- [IPOL_OUT.png]\n", argv[0]);
    return 2;
  }
  try {
    DisparityImage D_orig(argv[1]);
    DisparityImage D_ipol(D_orig);
    D_ipol.interpolateBackground();  // exactly as eval() does before scoring
    DisparityImage D_gt_occ(argv[2]);
    std::printf("{");
    PrintArray("occ_out", disparityErrorsOutlier(D_gt_occ, D_orig, D_ipol, false), false);
    if (argc == 5) D_ipol.write(argv[4]);
    if (std::string(argv[3]) != "-") {
      DisparityImage D_gt_noc(argv[3]);
      PrintArray("noc_out", disparityErrorsOutlier(D_gt_noc, D_orig, D_ipol, false), false);
      PrintArray("noc_avg", disparityErrorsAverage(D_gt_noc, D_orig, D_ipol, false), false);
    }
    PrintArray("occ_avg", disparityErrorsAverage(D_gt_occ, D_orig, D_ipol, false), true);
    std::printf("}\n");
  } catch (...) {
    std::fprintf(stderr, "kitti2012_driver: the devkit failed on %s\n", argv[1]);
    return 1;
  }
  return 0;
}
