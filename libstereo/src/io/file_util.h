// Private helpers shared by the readers and writers in src/io.
#pragma once

#include <cstdint>
#include <string>

namespace stereo::io::internal {

// Throws IoError ("cannot open 'path': <reason>") unless `path` is an existing, readable,
// non-directory file.
void CheckReadable(const std::string& path);
// The whole file as bytes; IoError when it cannot be opened or read. Files larger than
// `max_bytes` are an IoError too (protects against reading a huge file by mistake).
std::string ReadFileBytes(const std::string& path, uint64_t max_bytes = (uint64_t{1} << 36));
// The first `count` bytes (fewer if the file is shorter); IoError when it cannot be read.
std::string ReadFilePrefix(const std::string& path, size_t count);
// Lower-case extension including the dot (".pfm"), or "" when there is none.
std::string LowerExtension(const std::string& path);
// "'path'" for messages.
std::string Quote(const std::string& path);

}  // namespace stereo::io::internal
