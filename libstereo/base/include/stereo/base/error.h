// Errors thrown at the toolkit's API boundaries.
//
// Every message names the file, option or value at fault and what was expected, e.g.
//   IoError: "cannot open 'left.png': No such file or directory"
//   FormatError: "'disp.pfm': header says 640x480x1 floats but the file holds 1228796 bytes of data"
// Internal invariants use assert(); user mistakes always throw one of these.
#pragma once

#include <stdexcept>
#include <string>

namespace stereo {

// Base of every error the toolkit throws on purpose. The CLI maps it to exit code 1.
class Error : public std::runtime_error {
 public:
  explicit Error(const std::string& message) : std::runtime_error(message) {}
};

// A file could not be opened, read, written or renamed.
class IoError : public Error {
 public:
  using Error::Error;
};

// A file was read but its content is not what the format requires (corrupt PNG/PFM, bad header).
class FormatError : public Error {
 public:
  using Error::Error;
};

// A caller passed a value outside its documented range (options, sizes, disparity ranges).
class InvalidArgument : public Error {
 public:
  using Error::Error;
};

// A memory budget would be exceeded (see Context::max_memory_bytes).
class ResourceError : public Error {
 public:
  using Error::Error;
};

}  // namespace stereo
