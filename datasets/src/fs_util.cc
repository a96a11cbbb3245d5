#include "fs_util.h"

#include <algorithm>
#include <cctype>
#include <fstream>
#include <sstream>
#include <system_error>

#include "stereo/base/error.h"

namespace stereo::datasets::internal {

std::string Quote(const fs::path& path) { return "'" + path.string() + "'"; }

bool IsFile(const fs::path& path) {
  std::error_code ec;
  return fs::is_regular_file(path, ec);
}

bool IsDir(const fs::path& path) {
  std::error_code ec;
  return fs::is_directory(path, ec);
}

fs::path FirstExisting(const fs::path& dir, const std::vector<std::string>& names) {
  for (const auto& name : names) {
    if (IsFile(dir / name)) return dir / name;
  }
  return {};
}

namespace {

std::vector<fs::path> List(const fs::path& dir, bool want_dirs) {
  std::vector<fs::path> out;
  std::error_code ec;
  fs::directory_iterator it(dir, ec), end;
  if (ec) throw IoError("cannot list folder " + Quote(dir) + ": " + ec.message());
  for (; it != end; it.increment(ec)) {
    if (ec) throw IoError("cannot list folder " + Quote(dir) + ": " + ec.message());
    const fs::path p = it->path();
    if (want_dirs ? IsDir(p) : IsFile(p)) out.push_back(p);
  }
  if (ec) throw IoError("cannot list folder " + Quote(dir) + ": " + ec.message());
  std::sort(out.begin(), out.end());
  return out;
}

}  // namespace

std::vector<fs::path> ListDirs(const fs::path& dir) { return List(dir, true); }
std::vector<fs::path> ListFiles(const fs::path& dir) { return List(dir, false); }

std::string ReadText(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw IoError("cannot open " + Quote(path));
  std::ostringstream s;
  s << in.rdbuf();
  if (in.bad()) throw IoError("cannot read " + Quote(path));
  return s.str();
}

void PngSize(const fs::path& path, int* width, int* height) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw IoError("cannot open " + Quote(path));
  unsigned char h[24] = {};
  in.read(reinterpret_cast<char*>(h), sizeof(h));
  static const unsigned char kSignature[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  if (in.gcount() != 24 || !std::equal(kSignature, kSignature + 8, h) ||
      std::string(reinterpret_cast<char*>(h + 12), 4) != "IHDR") {
    throw FormatError(Quote(path) + ": not a PNG file (bad signature or IHDR chunk)");
  }
  auto be32 = [&](int at) {
    return (static_cast<uint32_t>(h[at]) << 24) | (static_cast<uint32_t>(h[at + 1]) << 16) |
           (static_cast<uint32_t>(h[at + 2]) << 8) | h[at + 3];
  };
  const uint32_t w = be32(16), hh = be32(20);
  if (w == 0 || hh == 0 || w > (1u << 20) || hh > (1u << 20)) {
    throw FormatError(Quote(path) + ": PNG header gives an implausible size " + std::to_string(w) +
                      "x" + std::to_string(hh));
  }
  *width = static_cast<int>(w);
  *height = static_cast<int>(hh);
}

std::string Lower(std::string text) {
  std::transform(text.begin(), text.end(), text.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return text;
}

}  // namespace stereo::datasets::internal
