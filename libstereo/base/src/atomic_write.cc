// Atomic file writes: write `<path>.tmp.<pid>` in the target's directory, then rename().
// rename() within one file system replaces the target in one step, so readers see either the
// old file or the complete new one, never a partial file.
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <memory>

#include "stereo/base/atomic_write.h"
#include "stereo/base/error.h"

namespace stereo::io {
namespace {

std::string Quote(const std::string& path) { return "'" + path + "'"; }

void CheckWritableDirectory(const std::string& path) {
  if (path.empty()) throw IoError("cannot write '': empty path");
  std::filesystem::path dir = std::filesystem::path(path).parent_path();
  if (dir.empty()) dir = ".";
  std::error_code ec;
  const auto status = std::filesystem::status(dir, ec);
  if (ec || !std::filesystem::exists(status)) {
    throw IoError("cannot write " + Quote(path) + ": directory " + Quote(dir.string()) + " does not exist");
  }
  if (!std::filesystem::is_directory(status)) {
    throw IoError("cannot write " + Quote(path) + ": " + Quote(dir.string()) + " is not a directory");
  }
  if (::access(dir.c_str(), W_OK | X_OK) != 0) {
    throw IoError("cannot write " + Quote(path) + ": directory " + Quote(dir.string()) +
                  " is not writable (" + std::strerror(errno) + ")");
  }
  if (std::filesystem::is_directory(std::filesystem::status(path, ec))) {
    throw IoError("cannot write " + Quote(path) + ": it is a directory");
  }
}

}  // namespace

void AtomicWrite(const std::string& path, const std::function<void(const std::string& tmp_path)>& write) {
  CheckWritableDirectory(path);
  const std::string tmp_path = path + ".tmp." + std::to_string(::getpid());
  std::error_code ec;
  try {
    write(tmp_path);
  } catch (...) {
    std::filesystem::remove(tmp_path, ec);
    throw;
  }
  if (!std::filesystem::exists(tmp_path, ec)) {
    throw IoError("cannot write " + Quote(path) + ": the writer did not create " + Quote(tmp_path));
  }
  if (std::rename(tmp_path.c_str(), path.c_str()) != 0) {
    const std::string reason = std::strerror(errno);
    std::filesystem::remove(tmp_path, ec);
    throw IoError("cannot rename " + Quote(tmp_path) + " to " + Quote(path) + ": " + reason);
  }
}

void WriteFileAtomic(const std::string& path, const std::string& content) {
  AtomicWrite(path, [&](const std::string& tmp_path) {
    std::unique_ptr<std::FILE, int (*)(std::FILE*)> file(std::fopen(tmp_path.c_str(), "wb"), &std::fclose);
    if (!file) throw IoError("cannot create " + Quote(tmp_path) + ": " + std::strerror(errno));
    if (!content.empty() && std::fwrite(content.data(), 1, content.size(), file.get()) != content.size()) {
      throw IoError("cannot write " + Quote(tmp_path) + ": " + std::strerror(errno));
    }
    // fclose flushes; a full disk often shows up only here.
    if (std::fclose(file.release()) != 0) {
      throw IoError("cannot write " + Quote(tmp_path) + ": " + std::strerror(errno));
    }
  });
}

}  // namespace stereo::io
