// Small filesystem helpers for layout detection: existence checks, sorted listings, tiny text
// files, PNG sizes from the header. Failures become the toolkit's errors naming the path.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

namespace stereo::datasets::internal {

namespace fs = std::filesystem;

std::string Quote(const fs::path& path);  // 'path'
bool IsFile(const fs::path& path);         // regular file (symlinks followed); never throws
bool IsDir(const fs::path& path);          // directory (symlinks followed); never throws
// The first of `names` that exists as a file in `dir`, or an empty path.
fs::path FirstExisting(const fs::path& dir, const std::vector<std::string>& names);
// Entries of `dir` sorted by name: sub-folders or regular files. Throws IoError.
std::vector<fs::path> ListDirs(const fs::path& dir);
std::vector<fs::path> ListFiles(const fs::path& dir);
// Whole content of a small text file. Throws IoError.
std::string ReadText(const fs::path& path);
// Width and height from a PNG header (24 bytes read). Throws IoError / FormatError.
void PngSize(const fs::path& path, int* width, int* height);
// Lower-case copy.
std::string Lower(std::string text);

}  // namespace stereo::datasets::internal
