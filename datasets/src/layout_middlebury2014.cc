// Middlebury 2014/2021 scene folders and ETH3D two-view scenes (the same file names).
#include <cstdlib>
#include <regex>

#include "layouts.h"
#include "stereo/base/error.h"
#include "stereo/core/io.h"

namespace stereo::datasets::internal {
namespace {

// MiddEval3 split folders; they are part of the scene id since each split holds the same names.
bool IsMiddEvalSplit(const std::string& name) {
  static const std::regex kSplit("(training|test|additional)[QHF]");
  return std::regex_match(name, kSplit);
}

// Full-resolution pixels per image pixel: the MiddEval3 split's letter, else the ratio of the
// calib width to the image width when it is 2 or 4 (a downsampled copy with the full calib.txt).
int FullResolutionScale(const std::string& split, const fs::path& im0, const io::MiddleburyCalib& calib) {
  if (IsMiddEvalSplit(split)) {
    const char letter = split.back();
    return letter == 'Q' ? 4 : letter == 'H' ? 2 : 1;
  }
  if (calib.width <= 0) return 1;
  int width = 0, height = 0;
  try {
    PngSize(im0, &width, &height);
  } catch (const Error&) {
    return 1;  // a damaged im0.png is reported by LoadScene, with the file's name
  }
  for (int scale : {2, 4}) {
    // MiddEval3 sizes are the full size divided and rounded down or to nearest.
    if (width > 0 && std::abs(calib.width - scale * width) < scale) return scale;
  }
  return 1;
}

// ETH3D: the scene sits in two_view_<split>/ (GT in two_view_<split>_gt/<scene>/), or, copied
// elsewhere, its calib.txt has ETH3D's tell-tale ndisp == width and no vmin/vmax.
bool LooksLikeEth3d(const fs::path& dir, const fs::path& calib) {
  const std::string parent = dir.parent_path().filename().string();
  if (parent.rfind("two_view_", 0) == 0) return true;
  if (calib.empty()) return false;
  const io::MiddleburyCalib c = io::ReadMiddleburyCalib(calib.string());
  return !c.has_vmin_vmax && c.ndisp > 0 && c.ndisp == c.width;
}

}  // namespace

bool DetectMiddlebury2014(const fs::path& dir, const DiscoverOptions& options, std::vector<SceneRef>* scenes) {
  const fs::path im0 = dir / "im0.png", im1 = dir / "im1.png";
  const fs::path calib = FirstExisting(dir, {"calib.txt"});
  const fs::path gt = FirstExisting(dir, {"disp0GT.pfm", "disp0.pfm"});
  const bool has0 = IsFile(im0), has1 = IsFile(im1);
  if (!has0 && !has1) return false;
  const bool marked = !calib.empty() || !gt.empty();
  if (!marked) return false;  // two images named im0/im1 alone are not enough to claim a layout
  const char* layout = "Middlebury 2014 / ETH3D scene";
  if (!has0) ThrowMissing(dir, layout, im0);
  if (!has1) ThrowMissing(dir, layout, im1);

  const std::string scene = dir.filename().string();
  if (LooksLikeEth3d(dir, calib)) {
    SceneRef ref = MakeRef(DatasetKind::kEth3d, scene);
    ref.left = im0.string();
    ref.right = im1.string();
    ref.calib = calib.string();
    // Official GT folder two_view_<split>_gt/<scene>/ next to two_view_<split>/, else in place.
    const fs::path gt_dir = dir.parent_path().parent_path() / (dir.parent_path().filename().string() + "_gt") / scene;
    fs::path eth_gt = FirstExisting(gt_dir, {"disp0GT.pfm"});
    fs::path mask = FirstExisting(gt_dir, {"mask0nocc.png"});
    if (eth_gt.empty()) eth_gt = FirstExisting(dir, {"disp0GT.pfm"});
    if (mask.empty()) mask = FirstExisting(dir, {"mask0nocc.png"});
    ref.ground_truth = eth_gt.string();
    if (!mask.empty()) {
      ref.nonoccluded_mask = mask.string();
      ref.mask_encoding = MaskEncoding::kMiddlebury2014;
    }
    ref.max_disparity = options.eth3d_max_disparity;
    scenes->push_back(ref);
    return true;
  }

  const std::string split = dir.parent_path().filename().string();
  SceneRef ref = MakeRef(DatasetKind::kMiddlebury2014, IsMiddEvalSplit(split) ? split + "/" + scene : scene);
  ref.left = im0.string();
  ref.right = im1.string();
  ref.ground_truth = gt.string();
  ref.ground_truth_right = FirstExisting(dir, {"disp1GT.pfm", "disp1.pfm"}).string();
  const fs::path mask = FirstExisting(dir, {"mask0nocc.png"});
  if (!mask.empty()) {
    ref.nonoccluded_mask = mask.string();
    ref.mask_encoding = MaskEncoding::kMiddlebury2014;
  }
  if (calib.empty()) ThrowMissing(dir, "Middlebury 2014 scene (its ndisp is the search range)", dir / "calib.txt");
  ref.calib = calib.string();
  const io::MiddleburyCalib c = io::ReadMiddleburyCalib(ref.calib);
  if (c.ndisp <= 0) {
    throw FormatError(Quote(calib) + ": ndisp must be a positive number of disparity levels, got " +
                      std::to_string(c.ndisp));
  }
  ref.full_resolution_scale = FullResolutionScale(split, im0, c);
  // A MiddEval3 split's calib.txt is at its resolution; a full-size one (found by the width
  // ratio) gives ndisp in full-resolution pixels.
  const int calib_scale = IsMiddEvalSplit(split) ? 1 : ref.full_resolution_scale;
  ref.max_disparity = (c.ndisp + calib_scale - 1) / calib_scale;
  ref.round_estimates = c.isint;
  scenes->push_back(ref);
  return true;
}

}  // namespace stereo::datasets::internal
