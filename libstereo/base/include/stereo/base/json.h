// The toolkit's one JSON reader and writer: safetensors headers (stereo::nn), spec and config
// files (stereo::core's spec reader), eval results and ablation tables (apps).
//
// Strict RFC 8259: duplicate object keys, trailing commas, comments, control characters and
// line breaks inside strings, unpaired surrogates, leading zeros and trailing text are errors.
// Hostile input cannot hurt: nesting is capped (ParseOptions::max_depth, so recursion is
// bounded) and every loop consumes input. Every problem is a json::SyntaxError carrying the byte
// offset, so each caller reports it in its own terms (spec files as 'path':LINE:COL).
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <string>
#include <utility>
#include <vector>

#include "stereo/base/error.h"

namespace stereo::json {

struct Value {
  enum class Kind { kNull, kBool, kNumber, kString, kArray, kObject };
  Kind kind = Kind::kNull;
  size_t offset = 0;        // byte offset where the value starts in the parsed text
  bool boolean = false;     // kBool
  double number = 0.0;      // kNumber (strtod of the text)
  bool is_integer = false;  // kNumber written without fraction/exponent and within int64
  int64_t integer = 0;      // kNumber when is_integer
  std::string string;       // kString: unescaped; kNumber: the number as written
  std::vector<Value> array;                           // kArray
  std::vector<std::pair<std::string, Value>> object;  // kObject, in file order, keys unique
  std::vector<size_t> key_offsets;                    // kObject: where each key starts

  bool IsString() const { return kind == Kind::kString; }
  bool IsNumber() const { return kind == Kind::kNumber; }
  bool IsObject() const { return kind == Kind::kObject; }
  bool IsArray() const { return kind == Kind::kArray; }
  // The value of `key` in an object, or nullptr (also for non-objects).
  const Value* Find(const std::string& key) const;
};

// A syntax error: `detail` says what was wrong, `offset` where (bytes from the text's start).
// what() is "JSON: <detail> at byte <offset>".
class SyntaxError : public FormatError {
 public:
  SyntaxError(size_t offset, const std::string& detail)
      : FormatError("JSON: " + detail + " at byte " + std::to_string(offset)), offset_(offset), detail_(detail) {}
  size_t offset() const { return offset_; }
  const std::string& detail() const { return detail_; }

 private:
  size_t offset_;
  std::string detail_;
};

struct ParseOptions {
  int max_depth = 64;      // nested objects/arrays, >= 1; deeper is an error at its bracket
  bool allow_bom = false;  // skip a leading UTF-8 byte order mark
  // Describes another offset inside a detail ("duplicate key 'x' (first at ...)", "the object
  // opened at ..."); empty = "byte N".
  std::function<std::string(size_t offset)> describe_offset;
};

// Parses the whole of `text` as one JSON value. Throws SyntaxError.
Value Parse(const std::string& text, const ParseOptions& options = {});

// For messages: "'x'", "end of line", or "0x01" for other control characters.
std::string CharName(char c);
// A value in single quotes for a message, cut after 40 bytes so that a hostile file cannot make
// huge messages.
std::string QuotedForMessage(const std::string& s);

// --- Writing --------------------------------------------------------------------------------
// A JSON string literal: quotes, backslashes and control characters escaped (\n \r \t \uXXXX).
std::string Quote(const std::string& s);
// The shortest text that reads back to the same double; NaN and infinities, which JSON cannot
// express, as the strings "nan", "inf", "-inf" (ReadNumber accepts them back).
std::string Number(double v);
// A number value or one of the strings Number writes for NaN / infinities; false otherwise.
bool ReadNumber(const Value& v, double* out);

}  // namespace stereo::json
