// A small strict JSON parser and writer, just enough for safetensors headers (RFC 8259 syntax;
// duplicate object keys, trailing commas, comments, control characters in strings, leading zeros
// and trailing garbage are all errors).
#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <utility>
#include <vector>

namespace stereo::nn::json {

struct Value {
  enum class Kind { kNull, kBool, kNumber, kString, kArray, kObject };
  Kind kind = Kind::kNull;
  bool boolean = false;
  double number = 0.0;
  bool is_integer = false;  // number written without fraction/exponent and within int64
  int64_t integer = 0;
  std::string string;
  std::vector<Value> array;
  std::vector<std::pair<std::string, Value>> object;  // in file order, keys unique
};

// Throws stereo::FormatError "<source>: JSON header: <what> at byte <offset>".
Value Parse(const std::string& text, const std::string& source);

// JSON string literal with escapes.
std::string Quote(const std::string& s);

}  // namespace stereo::nn::json
