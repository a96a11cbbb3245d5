#include "stereo/core/options.h"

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

std::string FormatFloatOption(float value) {
  std::ostringstream out;
  out << value;
  return out.str();
}

}  // namespace stereo
