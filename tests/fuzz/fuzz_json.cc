// Fuzz target: the one JSON reader (stereo/base/json.h) on its own. Any bytes must parse or
// throw json::SyntaxError at an offset inside the text — never crash, hang or throw anything else;
// what parses must parse again, identically, from the writer's text of its strings.
#include <cstdint>
#include <cstdlib>
#include <string>

#include "stereo/base/json.h"

namespace {

void CheckStrings(const stereo::json::Value& v) {
  if (v.kind == stereo::json::Value::Kind::kString) {
    if (stereo::json::Parse(stereo::json::Quote(v.string)).string != v.string) std::abort();
  }
  for (const auto& item : v.array) CheckStrings(item);
  for (const auto& [key, item] : v.object) {
    if (stereo::json::Parse(stereo::json::Quote(key)).string != key) std::abort();
    CheckStrings(item);
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    CheckStrings(stereo::json::Parse(text));
  } catch (const stereo::json::SyntaxError& e) {
    if (e.offset() > text.size()) std::abort();
  }
  return 0;
}
