// DiscoverScenes: walks a folder tree and asks every layout detector about each folder.
#include <algorithm>
#include <map>
#include <system_error>

#include "layouts.h"
#include "stereo/base/error.h"

namespace stereo::datasets {
namespace {

struct KindName {
  DatasetKind kind;
  const char* name;
};
constexpr KindName kKindNames[] = {
    {DatasetKind::kMiddlebury2014, "middlebury2014"}, {DatasetKind::kMiddlebury2005, "middlebury2005"},
    {DatasetKind::kMiddlebury2003, "middlebury2003"}, {DatasetKind::kMiddlebury2001, "middlebury2001"},
    {DatasetKind::kKitti2012, "kitti2012"},           {DatasetKind::kKitti2015, "kitti2015"},
    {DatasetKind::kEth3d, "eth3d"},                   {DatasetKind::kSceneFlow, "sceneflow"},
};

using internal::Detector;
using internal::fs::path;

constexpr Detector kDetectors[] = {
    internal::DetectKitti,          internal::DetectSceneFlow,      internal::DetectMiddlebury2014,
    internal::DetectMiddlebury2005, internal::DetectMiddlebury2001,
};

void Walk(const path& dir, int depth, const DiscoverOptions& options, std::vector<SceneRef>* scenes) {
  bool claimed = false;
  for (Detector detect : kDetectors) claimed = detect(dir, options, scenes) || claimed;
  if (claimed || depth >= options.max_depth) return;
  for (const path& sub : internal::ListDirs(dir)) {
    if (sub.filename().string().rfind('.', 0) == 0) continue;  // .git, .cache, ...
    Walk(sub, depth + 1, options, scenes);
  }
}

bool CheckRange(int value, const char* field, std::string* error) {
  if (value >= 1 && value <= 1024) return true;
  if (error) *error = std::string("DiscoverOptions.") + field + " must be in 1..1024, got " + std::to_string(value);
  return false;
}

}  // namespace

const char* DatasetKindName(DatasetKind kind) {
  for (const auto& k : kKindNames) {
    if (k.kind == kind) return k.name;
  }
  return "unknown";
}

bool ParseDatasetKind(const std::string& name, DatasetKind* kind) {
  for (const auto& k : kKindNames) {
    if (name == k.name) {
      *kind = k.kind;
      return true;
    }
  }
  return false;
}

metrics::Semantics SemanticsOf(DatasetKind kind) {
  switch (kind) {
    case DatasetKind::kKitti2012:
    case DatasetKind::kKitti2015: return metrics::Semantics::kKitti;
    case DatasetKind::kSceneFlow: return metrics::Semantics::kPlain;
    default: return metrics::Semantics::kMiddlebury;
  }
}

bool DiscoverOptions::IsValid(std::string* error) const {
  if (!CheckRange(kitti_max_disparity, "kitti_max_disparity", error)) return false;
  if (!CheckRange(eth3d_max_disparity, "eth3d_max_disparity", error)) return false;
  if (!CheckRange(sceneflow_max_disparity, "sceneflow_max_disparity", error)) return false;
  if (max_depth < 0 || max_depth > 64) {
    if (error) *error = "DiscoverOptions.max_depth must be in 0..64, got " + std::to_string(max_depth);
    return false;
  }
  return true;
}

namespace internal {

SceneRef MakeRef(DatasetKind kind, const std::string& tail, const std::string& dataset) {
  SceneRef ref;
  ref.kind = kind;
  ref.dataset = dataset.empty() ? DatasetKindName(kind) : dataset;
  ref.name = ref.dataset + "/" + tail;
  return ref;
}

void ThrowMissing(const fs::path& dir, const std::string& layout, const fs::path& missing) {
  throw FormatError(Quote(dir) + " looks like a " + layout + " but " + Quote(missing) + " is missing");
}

std::vector<std::string> LayoutDescriptions() {
  return {
      "Middlebury 2014/2021: <scene>/im0.png, im1.png, calib.txt [, disp0GT.pfm, mask0nocc.png]",
      "Middlebury 2005/2006: <scene>/view1.png, view5.png [, disp1.png, disp5.png, dmin.txt]",
      "Middlebury 2001/2003 v2: <scene>/imL.png, imR.png [, groundtruth.png, nonocc.png, all.png, info.txt]",
      "Middlebury 2001 tsukuba: scene1.row3.col3.ppm, scene1.row3.col4.ppm [, truedisp.row3.col3.pgm]",
      "Middlebury 2001/2003: <scene>/im2.png|ppm, im6.png|ppm [, disp2.png|pgm]",
      "KITTI 2012: <split>/image_0|colored_0, image_1|colored_1 with <id>_10.png [, disp_occ, disp_noc]",
      "KITTI 2015: <split>/image_2, image_3 with <id>_10.png [, disp_occ_0, disp_noc_0, obj_map]",
      "ETH3D two-view: two_view_<split>/<scene>/im0.png, im1.png, calib.txt [+ two_view_<split>_gt/<scene>/disp0GT.pfm]",
      "SceneFlow: frames_cleanpass|frames_finalpass/.../left|right/<f>.png [+ disparity/.../left/<f>.pfm]",
      "SceneFlow (flattened): RGB_cleanpass|RGB_finalpass/left|right/<f>.png [+ disparity/left/<f>.pfm]",
  };
}

}  // namespace internal

std::vector<SceneRef> DiscoverScenes(const std::string& root, const DiscoverOptions& options) {
  std::string error;
  if (!options.IsValid(&error)) throw InvalidArgument(error);
  if (root.empty()) throw InvalidArgument("DiscoverScenes: empty root path, expected a folder");
  std::error_code ec;
  const path given(root);
  if (!internal::fs::exists(given, ec)) {
    throw InvalidArgument("dataset root " + internal::Quote(given) + " does not exist");
  }
  if (!internal::IsDir(given)) {
    throw InvalidArgument("dataset root " + internal::Quote(given) + " is not a folder");
  }
  // Absolute and normalised, so that parent-folder names (split folders, two_view_*) are known
  // even for a root such as "." or "scene/".
  path dir = internal::fs::weakly_canonical(internal::fs::absolute(given, ec), ec);
  if (ec || dir.empty()) dir = internal::fs::absolute(given).lexically_normal();
  if (dir.filename().empty()) dir = dir.parent_path();

  std::vector<SceneRef> scenes;
  Walk(dir, 0, options, &scenes);
  if (scenes.empty()) {
    std::string message = "no recognisable stereo scene under " + internal::Quote(given) +
                          " (searched " + std::to_string(options.max_depth) + " folder levels); looked for:";
    for (const auto& line : internal::LayoutDescriptions()) message += "\n  " + line;
    throw InvalidArgument(message);
  }
  // Sorted by id, ties by left path; repeated ids get "#2", "#3", ... in that order.
  std::sort(scenes.begin(), scenes.end(), [](const SceneRef& a, const SceneRef& b) {
    return a.name != b.name ? a.name < b.name : a.left < b.left;
  });
  std::map<std::string, int> seen;
  for (SceneRef& ref : scenes) {
    const int count = ++seen[ref.name];
    if (count > 1) ref.name += "#" + std::to_string(count);
  }
  std::sort(scenes.begin(), scenes.end(),
            [](const SceneRef& a, const SceneRef& b) { return a.name < b.name; });
  return scenes;
}

}  // namespace stereo::datasets
