// Middlebury 2001 and 2003 scenes: the evaluation-v2 layout (imL/imR/groundtruth + masks +
// info.txt) and the original file names (tsukuba scene1.row3.colN, im2/im6 with disp2/disp6).
#include <cmath>
#include <map>
#include <sstream>

#include "layouts.h"
#include "stereo/base/error.h"

namespace stereo::datasets::internal {
namespace {

struct KnownScene {
  DatasetKind kind;
  float gt_scale;     // 8-bit GT: disparity = value / scale
  int max_disparity;  // exclusive search bound (the v2 evaluation's ndisp)
};

// The scenes of the 2001 and 2003 pages, at the size their GT scale refers to.
const KnownScene* FindKnown(const std::string& name) {
  static const std::map<std::string, KnownScene> kScenes = {
      {"tsukuba", {DatasetKind::kMiddlebury2001, 16.0f, 16}},
      {"venus", {DatasetKind::kMiddlebury2001, 8.0f, 20}},
      {"sawtooth", {DatasetKind::kMiddlebury2001, 8.0f, 20}},
      {"bull", {DatasetKind::kMiddlebury2001, 8.0f, 20}},
      {"poster", {DatasetKind::kMiddlebury2001, 8.0f, 20}},
      {"barn1", {DatasetKind::kMiddlebury2001, 8.0f, 20}},
      {"barn2", {DatasetKind::kMiddlebury2001, 8.0f, 20}},
      {"teddy", {DatasetKind::kMiddlebury2003, 4.0f, 60}},
      {"cones", {DatasetKind::kMiddlebury2003, 4.0f, 60}},
  };
  const auto it = kScenes.find(Lower(name));
  return it == kScenes.end() ? nullptr : &it->second;
}

// info.txt of the v2 layout: the GT scale, then the largest disparity (inclusive).
void ReadInfo(const fs::path& file, float* scale, int* max_disparity) {
  std::istringstream in(ReadText(file));
  double s = 0, m = 0;
  std::string extra;
  if (!(in >> s >> m) || (in >> extra) || !(s > 0) || s > 255 || m < 0 || m > 1e5 || m != std::floor(m)) {
    throw FormatError(Quote(file) +
                      ": expected two numbers, the GT scale (> 0, e.g. 16) and the largest disparity "
                      "(an integer >= 0, e.g. 15)");
  }
  *scale = static_cast<float>(s);
  *max_disparity = static_cast<int>(m) + 1;
}

void SetMask(const fs::path& dir, const char* name, std::string* field) {
  const fs::path p = FirstExisting(dir, {name});
  if (!p.empty()) *field = p.string();
}

bool DetectV2(const fs::path& dir, std::vector<SceneRef>* scenes) {
  const fs::path left = dir / "imL.png", right = dir / "imR.png";
  const fs::path gt = FirstExisting(dir, {"groundtruth.png"});
  const fs::path info = FirstExisting(dir, {"info.txt"});
  const bool has_l = IsFile(left), has_r = IsFile(right);
  if (!has_l && !has_r) return false;
  if (!has_l || !has_r) {
    if (gt.empty() && info.empty()) return false;
    ThrowMissing(dir, "Middlebury evaluation-v2 scene", has_l ? right : left);
  }
  const std::string scene = dir.filename().string();
  float scale = 0.0f;
  int max_disparity = 0;
  DatasetKind kind = DatasetKind::kMiddlebury2001;
  if (!info.empty()) {
    ReadInfo(info, &scale, &max_disparity);
    kind = scale == 4.0f ? DatasetKind::kMiddlebury2003 : DatasetKind::kMiddlebury2001;
  } else if (const KnownScene* known = FindKnown(scene)) {
    scale = known->gt_scale;
    max_disparity = known->max_disparity;
    kind = known->kind;
  } else {
    throw FormatError(Quote(dir) + ": Middlebury evaluation-v2 scene '" + scene +
                      "' has no info.txt and is not a known 2001/2003 scene, so its GT scale and "
                      "range are unknown; add info.txt with two lines: the GT scale and the largest disparity");
  }
  SceneRef ref = MakeRef(kind, scene);
  ref.left = left.string();
  ref.right = right.string();
  ref.ground_truth = gt.string();
  ref.gt_png_scale = scale;
  ref.max_disparity = max_disparity;
  SetMask(dir, "nonocc.png", &ref.nonoccluded_mask);
  if (!ref.nonoccluded_mask.empty()) ref.mask_encoding = MaskEncoding::kWhiteNonOccluded;
  SetMask(dir, "all.png", &ref.evaluation_mask);
  SetMask(dir, "disc.png", &ref.discontinuity_mask);
  scenes->push_back(ref);
  return true;
}

// Original 2001 tsukuba names (the centre row of its 5x5 grid: column 3 left, column 4 right).
bool DetectTsukubaOriginal(const fs::path& dir, std::vector<SceneRef>* scenes) {
  const fs::path left = dir / "scene1.row3.col3.ppm", right = dir / "scene1.row3.col4.ppm";
  const fs::path gt = FirstExisting(dir, {"truedisp.row3.col3.pgm"});
  if (!IsFile(left)) return false;
  if (!IsFile(right)) ThrowMissing(dir, "Middlebury 2001 tsukuba scene", right);
  SceneRef ref = MakeRef(DatasetKind::kMiddlebury2001, dir.filename().string());
  ref.left = left.string();
  ref.right = right.string();
  ref.ground_truth = gt.string();
  ref.gt_png_scale = 16.0f;
  ref.max_disparity = 16;
  scenes->push_back(ref);
  return true;
}

// im2/im6 with disp2 (left GT) and disp6 (right GT), .png or .ppm/.pgm.
bool DetectIm2Im6(const fs::path& dir, std::vector<SceneRef>* scenes) {
  const fs::path left = FirstExisting(dir, {"im2.png", "im2.ppm"});
  const fs::path right = FirstExisting(dir, {"im6.png", "im6.ppm"});
  const fs::path gt = FirstExisting(dir, {"disp2.png", "disp2.pgm"});
  if (left.empty() && right.empty()) return false;
  if (left.empty() || right.empty()) {
    if (gt.empty()) return false;
    ThrowMissing(dir, "Middlebury 2001/2003 scene (im2/im6)", left.empty() ? dir / "im2.png" : dir / "im6.png");
  }
  const std::string scene = dir.filename().string();
  const KnownScene* known = FindKnown(scene);
  SceneRef ref;
  if (known != nullptr && known->kind == DatasetKind::kMiddlebury2001) {
    ref = MakeRef(DatasetKind::kMiddlebury2001, scene);
    ref.gt_png_scale = known->gt_scale;
    ref.max_disparity = known->max_disparity;
  } else {
    // 2003 (teddy, cones): scale 4 and 60 levels at the 450 px quarter size; half and full size
    // scale both. PPM headers are not parsed: .ppm files are taken as quarter size.
    ref = MakeRef(DatasetKind::kMiddlebury2003, scene);
    int width = 450, height = 0;
    if (left.extension() == ".png") PngSize(left, &width, &height);
    const int scale = width >= 1350 ? 1 : width >= 675 ? 2 : 4;
    ref.gt_png_scale = static_cast<float>(scale);
    ref.max_disparity = 240 / scale;
  }
  ref.left = left.string();
  ref.right = right.string();
  ref.ground_truth = gt.string();
  ref.ground_truth_right = FirstExisting(dir, {"disp6.png", "disp6.pgm"}).string();
  // The v2 evaluation masks apply to the original names too (they describe the left view).
  SetMask(dir, "nonocc.png", &ref.nonoccluded_mask);
  if (!ref.nonoccluded_mask.empty()) ref.mask_encoding = MaskEncoding::kWhiteNonOccluded;
  SetMask(dir, "all.png", &ref.evaluation_mask);
  SetMask(dir, "disc.png", &ref.discontinuity_mask);
  scenes->push_back(ref);
  return true;
}

}  // namespace

bool DetectMiddlebury2001(const fs::path& dir, const DiscoverOptions&, std::vector<SceneRef>* scenes) {
  // Each sub-layout claims the folder on its own; a folder may hold several (same id -> "#2").
  bool claimed = DetectV2(dir, scenes);
  claimed = DetectTsukubaOriginal(dir, scenes) || claimed;
  claimed = DetectIm2Im6(dir, scenes) || claimed;
  return claimed;
}

}  // namespace stereo::datasets::internal
