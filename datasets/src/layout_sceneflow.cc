// SceneFlow (Mayer et al. 2016): the official frames_*pass trees and STTR's flattened sample.
#include <functional>

#include "layouts.h"
#include "stereo/base/error.h"

namespace stereo::datasets::internal {
namespace {

std::string IfFile(const fs::path& path) { return IsFile(path) ? path.string() : std::string(); }

bool IsPng(const fs::path& file) { return Lower(file.extension().string()) == ".png"; }

// Official tree: <pass>/<rel>/left/<f>.png, GT <pass>/../disparity/<rel>/left/<f>.pfm.
void DetectOfficial(const fs::path& pass_dir, const DiscoverOptions& options, std::vector<SceneRef>* scenes) {
  const fs::path gt_root = pass_dir.parent_path() / "disparity";
  const std::string pass = pass_dir.filename().string();
  std::function<void(const fs::path&, int)> walk = [&](const fs::path& dir, int depth) {
    const fs::path left_dir = dir / "left", right_dir = dir / "right";
    if (IsDir(left_dir) && IsDir(right_dir)) {
      const fs::path rel = dir.lexically_relative(pass_dir);
      for (const auto& left : ListFiles(left_dir)) {
        if (!IsPng(left)) continue;
        const fs::path right = right_dir / left.filename();
        if (!IsFile(right)) ThrowMissing(dir, "SceneFlow frames folder", right);
        const std::string stem = left.stem().string();
        const std::string tail = pass + "/" + (rel == "." ? std::string() : rel.generic_string() + "/") + stem;
        SceneRef ref = MakeRef(DatasetKind::kSceneFlow, tail);
        ref.left = left.string();
        ref.right = right.string();
        ref.ground_truth = IfFile(gt_root / rel / "left" / (stem + ".pfm"));
        ref.ground_truth_right = IfFile(gt_root / rel / "right" / (stem + ".pfm"));
        ref.max_disparity = options.sceneflow_max_disparity;
        scenes->push_back(ref);
      }
      return;
    }
    if (depth >= options.max_depth) return;
    for (const auto& sub : ListDirs(dir)) {
      if (sub.filename().string().rfind('.', 0) != 0) walk(sub, depth + 1);
    }
  };
  walk(pass_dir, 0);
}

// STTR sample: RGB_<pass>/{left,right}/<f>.png, disparity/{left,right}/<f>.pfm,
// occlusion/{left,right}/<f>.png next to it.
void DetectFlattened(const fs::path& pass_dir, const DiscoverOptions& options, std::vector<SceneRef>* scenes) {
  const fs::path root = pass_dir.parent_path();
  const std::string pass = pass_dir.filename().string();
  for (const auto& left : ListFiles(pass_dir / "left")) {
    if (!IsPng(left)) continue;
    const fs::path right = pass_dir / "right" / left.filename();
    if (!IsFile(right)) ThrowMissing(pass_dir, "SceneFlow (flattened) folder", right);
    const std::string stem = left.stem().string();
    SceneRef ref = MakeRef(DatasetKind::kSceneFlow, pass + "/" + stem);
    ref.left = left.string();
    ref.right = right.string();
    ref.ground_truth = IfFile(root / "disparity" / "left" / (stem + ".pfm"));
    ref.ground_truth_right = IfFile(root / "disparity" / "right" / (stem + ".pfm"));
    ref.nonoccluded_mask = IfFile(root / "occlusion" / "left" / (stem + ".png"));
    if (!ref.nonoccluded_mask.empty()) ref.mask_encoding = MaskEncoding::kNonZeroOccluded;
    ref.max_disparity = options.sceneflow_max_disparity;
    scenes->push_back(ref);
  }
}

}  // namespace

bool DetectSceneFlow(const fs::path& dir, const DiscoverOptions& options, std::vector<SceneRef>* scenes) {
  const std::string name = dir.filename().string();
  if (name == "frames_cleanpass" || name == "frames_finalpass") {
    DetectOfficial(dir, options, scenes);
    return true;
  }
  if ((name == "RGB_cleanpass" || name == "RGB_finalpass") && IsDir(dir / "left") && IsDir(dir / "right")) {
    DetectFlattened(dir, options, scenes);
    return true;
  }
  return false;
}

}  // namespace stereo::datasets::internal
