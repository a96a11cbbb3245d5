#include "stereo/core/options.h"

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <sstream>

namespace stereo {

const char* OptionTypeName(OptionType type) {
  switch (type) {
    case OptionType::kInt: return "int";
    case OptionType::kFloat: return "float";
    case OptionType::kBool: return "bool";
    case OptionType::kString: return "string";
    case OptionType::kChoice: return "choice";
  }
  return "?";
}

bool ParseIntOption(const std::string& text, int* value, std::string* error) {
  if (text.empty()) { *error = "expected an integer, got nothing"; return false; }
  char* end = nullptr;
  errno = 0;
  const long v = std::strtol(text.c_str(), &end, 10);
  if (*end != '\0') { *error = "expected an integer, got '" + text + "'"; return false; }
  if (errno == ERANGE || v < -2147483647L || v > 2147483647L) {
    *error = "integer '" + text + "' is out of range";
    return false;
  }
  *value = static_cast<int>(v);
  return true;
}

bool ParseFloatOption(const std::string& text, float* value, std::string* error) {
  if (text.empty()) { *error = "expected a number, got nothing"; return false; }
  char* end = nullptr;
  errno = 0;
  const double v = std::strtod(text.c_str(), &end);
  if (*end != '\0' || !std::isfinite(v)) {
    *error = "expected a finite number, got '" + text + "'";
    return false;
  }
  *value = static_cast<float>(v);
  return true;
}

bool ParseBoolOption(const std::string& text, bool* value, std::string* error) {
  if (text == "true" || text == "1" || text == "yes" || text == "on") { *value = true; return true; }
  if (text == "false" || text == "0" || text == "no" || text == "off") { *value = false; return true; }
  *error = "expected true/false, got '" + text + "'";
  return false;
}

bool OptionRange::Contains(double value) const {
  if (empty()) return true;
  if (!std::isfinite(value)) return false;
  if (min && (min_open ? !(value > *min) : !(value >= *min))) return false;
  if (max && (max_open ? !(value < *max) : !(value <= *max))) return false;
  if (odd && std::fmod(value, 2.0) == 0.0) return false;
  if (odd && std::nearbyint(value) != value) return false;
  if (!allowed.empty() && std::find(allowed.begin(), allowed.end(), value) == allowed.end()) return false;
  return true;
}

namespace {
std::string FormatBound(double v) {
  std::ostringstream out;
  out << v;
  return out.str();
}
}  // namespace

std::string OptionRange::Describe() const {
  std::vector<std::string> parts;
  if (odd) parts.push_back("odd");
  if (min && max) {
    if (!min_open && !max_open) {
      parts.push_back("in " + FormatBound(*min) + ".." + FormatBound(*max));
    } else {
      parts.push_back(std::string("in ") + (min_open ? "(" : "[") + FormatBound(*min) + ", " + FormatBound(*max) +
                      (max_open ? ")" : "]"));
    }
  } else if (min) {
    parts.push_back((min_open ? "> " : ">= ") + FormatBound(*min));
  } else if (max) {
    parts.push_back((max_open ? "< " : "<= ") + FormatBound(*max));
  }
  if (!allowed.empty()) {
    std::string list;  // "3 or 5", "4, 8 or 16"
    for (size_t i = 0; i < allowed.size(); ++i) {
      list += (i == 0 ? "" : i + 1 == allowed.size() ? " or " : ", ") + FormatBound(allowed[i]);
    }
    parts.push_back(list);
  }
  std::string out;
  for (const std::string& p : parts) out += (out.empty() ? "" : " and ") + p;
  return out;
}

std::string FormatFloatOption(float value) {
  std::ostringstream out;
  out << value;
  return out.str();
}

}  // namespace stereo
