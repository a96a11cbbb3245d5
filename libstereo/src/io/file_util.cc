#include "io/file_util.h"

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <memory>

#include "stereo/base/error.h"

namespace stereo::io::internal {

std::string Quote(const std::string& path) { return "'" + path + "'"; }

void CheckReadable(const std::string& path) {
  std::error_code ec;
  const auto status = std::filesystem::status(path, ec);
  if (ec || !std::filesystem::exists(status)) {
    throw IoError("cannot open " + Quote(path) + ": No such file or directory");
  }
  if (std::filesystem::is_directory(status)) {
    throw IoError("cannot open " + Quote(path) + ": is a directory, expected a file");
  }
  // Opening is the only reliable permission test (ACLs, root, network file systems).
  std::FILE* file = std::fopen(path.c_str(), "rb");
  if (file == nullptr) throw IoError("cannot open " + Quote(path) + ": " + std::strerror(errno));
  std::fclose(file);
}

std::string ReadFileBytes(const std::string& path, uint64_t max_bytes) {
  CheckReadable(path);
  std::unique_ptr<std::FILE, int (*)(std::FILE*)> file(std::fopen(path.c_str(), "rb"), &std::fclose);
  if (!file) throw IoError("cannot open " + Quote(path) + ": " + std::strerror(errno));
  std::error_code ec;
  const uint64_t size = std::filesystem::file_size(path, ec);
  if (ec) throw IoError("cannot read the size of " + Quote(path) + ": " + ec.message());
  if (size > max_bytes) {
    throw IoError(Quote(path) + " holds " + std::to_string(size) + " bytes, more than the limit of " +
                  std::to_string(max_bytes));
  }
  std::string bytes(static_cast<size_t>(size), '\0');
  const size_t got = size == 0 ? 0 : std::fread(bytes.data(), 1, bytes.size(), file.get());
  if (got != bytes.size()) {
    throw IoError("cannot read " + Quote(path) + ": got " + std::to_string(got) + " of " +
                  std::to_string(size) + " bytes");
  }
  return bytes;
}

std::string ReadFilePrefix(const std::string& path, size_t count) {
  CheckReadable(path);
  std::unique_ptr<std::FILE, int (*)(std::FILE*)> file(std::fopen(path.c_str(), "rb"), &std::fclose);
  if (!file) throw IoError("cannot open " + Quote(path) + ": " + std::strerror(errno));
  std::string bytes(count, '\0');
  const size_t got = std::fread(bytes.data(), 1, count, file.get());
  if (got < count && std::ferror(file.get())) throw IoError("cannot read " + Quote(path) + ": " + std::strerror(errno));
  bytes.resize(got);
  return bytes;
}

std::string LowerExtension(const std::string& path) {
  std::string ext = std::filesystem::path(path).extension().string();
  for (char& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return ext;
}

}  // namespace stereo::io::internal
