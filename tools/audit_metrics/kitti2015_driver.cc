// Audit driver (ours) around the KITTI 2015 scene flow devkit's disparity scoring. Compiled by
// tools/audit_metrics.py together with a public copy of the devkit (never committed):
//   g++ -I<devkit>/cpp -DKITTI_DEVKIT_SOURCE='"<devkit>/cpp/evaluate_scene_flow.cpp"' kitti2015_driver.cc -lpng
//   kitti2015_driver EST.png GT_OCC.png GT_NOC.png|- OBJ_MAP.png|-
// prints disparityErrorsOutlier for disp_occ ("occ") and, when given, disp_noc ("noc"): counts of
// D1 outliers / pixels for bg, bg estimated, fg, fg estimated, all, all estimated, then density.
// Without an obj_map every pixel is background (the devkit's O_map value 0), as the server
// would see a frame without objects.
#include <cstdio>
#include <string>
#include <vector>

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
  if (argc != 5) {
    std::fprintf(stderr, "usage: %s EST.png GT_OCC.png GT_NOC.png|- OBJ_MAP.png|-\n", argv[0]);
    return 2;
  }
  try {
    DisparityImage D_orig(argv[1]);
    DisparityImage D_ipol(D_orig);
    D_ipol.interpolateBackground();
    DisparityImage D_gt_occ(argv[2]);
    const std::string noc = argv[3], obj = argv[4];
    IntegerImage O_map = obj == "-" ? IntegerImage(D_gt_occ.width(), D_gt_occ.height()) : IntegerImage(obj);
    std::printf("{");
    if (noc != "-") {
      DisparityImage D_gt_noc(noc);
      PrintArray("noc", disparityErrorsOutlier(D_gt_noc, D_orig, D_ipol, O_map), false);
    }
    PrintArray("occ", disparityErrorsOutlier(D_gt_occ, D_orig, D_ipol, O_map), true);
    std::printf("}\n");
  } catch (...) {
    std::fprintf(stderr, "kitti2015_driver: the devkit failed on %s\n", argv[1]);
    return 1;
  }
  return 0;
}
