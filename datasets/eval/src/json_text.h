// JSON text helpers for the results document (written by hand: OpenCV's FileStorage writer
// cannot emit arbitrary key names).
#pragma once

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>

namespace stereo::eval {

inline std::string JsonString(const std::string& s) {
  std::string out = "\"";
  for (char c : s) {
    if (c == '"' || c == '\\') { out += '\\'; out += c; }
    else if (c == '\n') out += "\\n";
    else if (c == '\t') out += "\\t";
    else if (static_cast<unsigned char>(c) < 0x20) out += ' ';
    else out += c;
  }
  return out + "\"";
}

// Shortest text that reads back to the same double; NaN / INF as strings.
inline std::string JsonNumber(double v) {
  if (std::isnan(v)) return "\"nan\"";
  if (std::isinf(v)) return v > 0 ? "\"inf\"" : "\"-inf\"";
  char buffer[64];
  for (int precision = 6; precision <= 17; ++precision) {
    std::snprintf(buffer, sizeof(buffer), "%.*g", precision, v);
    if (std::strtod(buffer, nullptr) == v) break;
  }
  std::string out = buffer;
  // OpenCV's JSON reader needs a digit after the exponent sign and reads "1e5" as real: fine.
  return out;
}

// The results document without its closing brace (RenderTables appends a summary).
struct EvalRun;
std::string ResultsJsonBody(const EvalRun& run);

}  // namespace stereo::eval
