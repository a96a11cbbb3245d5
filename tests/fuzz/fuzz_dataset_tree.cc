// Fuzz target: dataset auto-detection on a directory tree built from the input.
//
// Input: lines "relative/path|content". Paths are sanitised (letters, digits, '_', '-', '.',
// '/', at most 6 levels, no '..'); content is written verbatim (may be empty). A line ending in
// '/' makes a directory. DiscoverScenes and LoadScene on the result must either succeed or throw
// stereo::Error.
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include <unistd.h>

#include "stereo/base/error.h"
#include "stereo/datasets/dataset.h"

namespace fs = std::filesystem;

namespace {

bool SanitisePath(const std::string& raw, std::string* out) {
  if (raw.empty() || raw.size() > 120 || raw[0] == '/') return false;
  int depth = 0;
  for (char c : raw) {
    const bool ok = std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-' ||
                    c == '.' || c == '/';
    if (!ok) return false;
    depth += c == '/';
  }
  if (depth > 6 || raw.find("..") != std::string::npos) return false;
  *out = raw;
  return true;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const fs::path root = fs::temp_directory_path() / ("stereo_fuzz_tree_" + std::to_string(getpid()));
  std::error_code ec;
  fs::remove_all(root, ec);
  fs::create_directories(root);
  std::istringstream lines(std::string(reinterpret_cast<const char*>(data), size));
  std::string line;
  int files = 0;
  while (std::getline(lines, line) && files < 64) {
    const size_t bar = line.find('|');
    std::string rel;
    if (!SanitisePath(line.substr(0, bar), &rel)) continue;
    const fs::path p = root / rel;
    if (rel.back() == '/') {
      fs::create_directories(p, ec);
      continue;
    }
    fs::create_directories(p.parent_path(), ec);
    if (ec || fs::is_directory(p)) continue;
    std::ofstream(p, std::ios::binary) << (bar == std::string::npos ? "" : line.substr(bar + 1));
    ++files;
  }
  try {
    for (const auto& ref : stereo::datasets::DiscoverScenes(root.string())) {
      try {
        (void)stereo::datasets::LoadScene(ref);
      } catch (const stereo::Error&) {
      }
    }
  } catch (const stereo::Error&) {
  }
  fs::remove_all(root, ec);
  return 0;
}
