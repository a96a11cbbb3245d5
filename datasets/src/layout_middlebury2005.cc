// Middlebury 2005/2006 scene folders: view1.png / view5.png with 8-bit GT disp1.png / disp5.png.
#include <cmath>
#include <cstdlib>
#include <regex>
#include <set>
#include <sstream>

#include "layouts.h"
#include "stereo/base/error.h"

namespace stereo::datasets::internal {
namespace {

// The 2006 scenes (Scharstein & Pal 2007); every other view1/view5 folder is taken as 2005.
bool Is2006Scene(const std::string& name) {
  static const std::set<std::string> kNames = {
      "aloe", "baby1", "baby2", "baby3", "bowling1", "bowling2", "cloth1", "cloth2", "cloth3",
      "cloth4", "flowerpots", "lampshade1", "lampshade2", "midd1", "midd2", "monopoly", "plastic",
      "rocks1", "rocks2", "wood1", "wood2"};
  return kNames.count(Lower(name)) != 0;
}

// GT scale from the image width: full size 1240..1396 px, half 620..698, third 413..465.
int ScaleFromWidth(int width) { return width >= 1000 ? 1 : width >= 550 ? 2 : 3; }

double ParseNumber(const fs::path& file, const std::string& text, int line) {
  char* end = nullptr;
  const double value = std::strtod(text.c_str(), &end);
  if (text.empty() || end == text.c_str() || *end != '\0' || !std::isfinite(value)) {
    throw FormatError(Quote(file) + " line " + std::to_string(line) + ": expected a number, got '" + text + "'");
  }
  return value;
}

std::string Trim(const std::string& s) {
  const size_t b = s.find_first_not_of(" \t\r\n");
  if (b == std::string::npos) return "";
  return s.substr(b, s.find_last_not_of(" \t\r\n") - b + 1);
}

// drange.txt: "dmin=<int>" and "dmax=<int>" lines (the file several SGM codes ship).
void ReadDrange(const fs::path& file, int* dmin, int* dmax) {
  std::istringstream lines(ReadText(file));
  std::string line;
  bool has_min = false, has_max = false;
  for (int number = 1; std::getline(lines, line); ++number) {
    line = Trim(line);
    if (line.empty()) continue;
    const size_t eq = line.find('=');
    if (eq == std::string::npos) {
      throw FormatError(Quote(file) + " line " + std::to_string(number) + ": expected dmin=<n> or dmax=<n>, got '" + line + "'");
    }
    const std::string key = Trim(line.substr(0, eq));
    const double value = ParseNumber(file, Trim(line.substr(eq + 1)), number);
    if (value != std::floor(value)) {
      throw FormatError(Quote(file) + " line " + std::to_string(number) + ": " + key + " must be an integer");
    }
    if (key == "dmin") { *dmin = static_cast<int>(value); has_min = true; }
    else if (key == "dmax") { *dmax = static_cast<int>(value); has_max = true; }
  }
  if (!has_min || !has_max || *dmax <= *dmin) {
    throw FormatError(Quote(file) + ": expected lines dmin=<n> and dmax=<n> with dmax > dmin");
  }
}

}  // namespace

bool DetectMiddlebury2005(const fs::path& dir, const DiscoverOptions&, std::vector<SceneRef>* scenes) {
  const fs::path view1 = dir / "view1.png", view5 = dir / "view5.png";
  const fs::path gt = FirstExisting(dir, {"disp1.png"});
  const bool has1 = IsFile(view1), has5 = IsFile(view5);
  if (!has1 && !has5) return false;
  if (!has1 || !has5) {
    if (gt.empty() && !IsFile(dir / "disp5.png")) return false;
    ThrowMissing(dir, "Middlebury 2005/2006 scene", has1 ? view5 : view1);
  }
  const std::string scene = dir.filename().string();
  const std::string parent = dir.parent_path().filename().string();
  static const std::regex kSizeFolder("(Full|Half|Third)Size", std::regex::icase);
  const std::string tail = std::regex_match(parent, kSizeFolder) ? parent + "/" + scene : scene;
  SceneRef ref = MakeRef(DatasetKind::kMiddlebury2005, tail, Is2006Scene(scene) ? "middlebury2006" : "middlebury2005");
  ref.left = view1.string();
  ref.right = view5.string();
  ref.ground_truth = gt.string();
  ref.ground_truth_right = FirstExisting(dir, {"disp5.png"}).string();
  int width = 0, height = 0;
  PngSize(view1, &width, &height);
  const int scale = ScaleFromWidth(width);
  ref.gt_png_scale = static_cast<float>(scale);
  // 128 levels at half size, scaled with the image.
  ref.min_disparity = 0;
  ref.max_disparity = (256 + scale - 1) / scale;
  const fs::path drange = FirstExisting(dir, {"drange.txt"});
  if (!drange.empty()) ReadDrange(drange, &ref.min_disparity, &ref.max_disparity);
  const fs::path dmin = FirstExisting(dir, {"dmin.txt"});
  if (!dmin.empty()) ref.dmin_offset = static_cast<float>(ParseNumber(dmin, Trim(ReadText(dmin)), 1));
  scenes->push_back(ref);
  return true;
}

}  // namespace stereo::datasets::internal
