// KITTI 2012 and 2015 split folders (training/, testing/): one scene per <id>_10 frame.
#include <regex>
#include <set>

#include "layouts.h"
#include "stereo/base/error.h"

namespace stereo::datasets::internal {
namespace {

// "000046_10.png": the reference frame of each pair (other indices are optical-flow frames).
std::set<std::string> Frames(const fs::path& dir) {
  static const std::regex kFrame("[0-9]{6}_10\\.png");
  std::set<std::string> frames;
  if (!IsDir(dir)) return frames;
  for (const auto& file : ListFiles(dir)) {
    const std::string name = file.filename().string();
    if (std::regex_match(name, kFrame)) frames.insert(name);
  }
  return frames;
}

std::string IfFile(const fs::path& path) { return IsFile(path) ? path.string() : std::string(); }

void SetGroundTruth(const fs::path& split, const char* occ, const char* noc, const std::string& frame,
                    SceneRef* ref) {
  const std::string all = IfFile(split / occ / frame), visible = IfFile(split / noc / frame);
  ref->ground_truth = all.empty() ? visible : all;
  if (!visible.empty()) {
    ref->nonoccluded_mask = visible;
    ref->mask_encoding = MaskEncoding::kValidDisparity;
  }
}

void DetectKitti2015(const fs::path& split, const DiscoverOptions& options, std::vector<SceneRef>* scenes) {
  for (const std::string& frame : Frames(split / "image_2")) {
    const fs::path right = split / "image_3" / frame;
    if (!IsFile(right)) ThrowMissing(split, "KITTI 2015 split folder", right);
    const std::string id = frame.substr(0, 6);
    SceneRef ref = MakeRef(DatasetKind::kKitti2015, split.filename().string() + "/" + frame.substr(0, 9));
    ref.left = (split / "image_2" / frame).string();
    ref.right = right.string();
    SetGroundTruth(split, "disp_occ_0", "disp_noc_0", frame, &ref);
    ref.object_map = IfFile(split / "obj_map" / frame);
    ref.calib = IfFile(split / "calib_cam_to_cam" / (id + ".txt"));
    ref.max_disparity = options.kitti_max_disparity;
    scenes->push_back(ref);
  }
}

void DetectKitti2012(const fs::path& split, const DiscoverOptions& options, std::vector<SceneRef>* scenes) {
  std::set<std::string> frames = Frames(split / "colored_0");
  const std::set<std::string> gray = Frames(split / "image_0");
  frames.insert(gray.begin(), gray.end());
  for (const std::string& frame : frames) {
    // Colour when the colour pair is complete, else the grayscale pair.
    const fs::path cl = split / "colored_0" / frame, cr = split / "colored_1" / frame;
    const fs::path gl = split / "image_0" / frame, gr = split / "image_1" / frame;
    SceneRef ref = MakeRef(DatasetKind::kKitti2012, split.filename().string() + "/" + frame.substr(0, 9));
    if (IsFile(cl) && IsFile(cr)) {
      ref.left = cl.string();
      ref.right = cr.string();
    } else if (IsFile(gl) && IsFile(gr)) {
      ref.left = gl.string();
      ref.right = gr.string();
    } else {
      ThrowMissing(split, "KITTI 2012 split folder", IsFile(cl) ? cr : gr);
    }
    SetGroundTruth(split, "disp_occ", "disp_noc", frame, &ref);
    ref.calib = IfFile(split / "calib" / (frame.substr(0, 6) + ".txt"));
    ref.max_disparity = options.kitti_max_disparity;
    scenes->push_back(ref);
  }
}

}  // namespace

bool DetectKitti(const fs::path& dir, const DiscoverOptions& options, std::vector<SceneRef>* scenes) {
  // A left folder with its right folder or a GT folder next to it; a missing right frame is
  // then reported by name instead of the split being silently skipped.
  const bool is2015 = IsDir(dir / "image_2") &&
                      (IsDir(dir / "image_3") || IsDir(dir / "disp_occ_0") || IsDir(dir / "disp_noc_0"));
  const bool gt2012 = IsDir(dir / "disp_occ") || IsDir(dir / "disp_noc");
  const bool is2012 = (IsDir(dir / "image_0") && (IsDir(dir / "image_1") || gt2012)) ||
                      (IsDir(dir / "colored_0") && (IsDir(dir / "colored_1") || gt2012));
  if (is2015) DetectKitti2015(dir, options, scenes);
  if (is2012) DetectKitti2012(dir, options, scenes);
  return is2015 || is2012;
}

}  // namespace stereo::datasets::internal
