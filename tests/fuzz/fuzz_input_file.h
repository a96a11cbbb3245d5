// Fuzz inputs arrive as bytes; the readers under test take paths. This writes the bytes to one
// per-process scratch file (in /dev/shm when available, which keeps the fuzzers fast).
#pragma once

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <string>

#include <unistd.h>

namespace stereo::fuzz {

inline std::string WriteFuzzInput(const uint8_t* data, size_t size, const char* extension) {
  static const std::string dir = access("/dev/shm", W_OK) == 0 ? "/dev/shm" : "/tmp";
  const std::string path = dir + "/stereo_fuzz_" + std::to_string(getpid()) + extension;
  std::FILE* f = std::fopen(path.c_str(), "wb");
  if (f == nullptr) std::abort();
  if (size > 0 && std::fwrite(data, 1, size, f) != size) std::abort();
  std::fclose(f);
  return path;
}

}  // namespace stereo::fuzz
