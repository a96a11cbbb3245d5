#include <algorithm>

#include "stereo/core/spec.h"

namespace stereo {
namespace {

// "message\n  text\n  ^^^^": newlines and tabs become spaces so the caret column stays right.
std::string WithCaret(const std::string& message, const std::string& text, SpecSpan span,
                      const std::string& source) {
  std::string shown = text;
  std::replace_if(shown.begin(), shown.end(), [](char c) { return c == '\n' || c == '\r' || c == '\t'; }, ' ');
  const size_t position = std::min(span.position, shown.size());
  const size_t length = std::max<size_t>(1, span.length);
  std::string out = source.empty() ? message : source + ": " + message;
  out += "\n  " + shown + "\n  " + std::string(position, ' ') + std::string(length, '^');
  return out;
}

}  // namespace

SpecError::SpecError(const std::string& message, const std::string& text, SpecSpan span,
                     const std::string& source)
    : InvalidArgument(WithCaret(message, text, span, source)), message_(message), text_(text), span_(span) {}

std::vector<std::string> SplitTopLevel(const std::string& text, char separator) {
  std::vector<std::string> pieces;
  std::string current;
  int depth = 0;
  char quote = 0;
  auto flush = [&]() {
    const size_t b = current.find_first_not_of(" \t\r\n");
    const size_t e = current.find_last_not_of(" \t\r\n");
    pieces.push_back(b == std::string::npos ? std::string() : current.substr(b, e - b + 1));
    current.clear();
  };
  for (size_t i = 0; i < text.size(); ++i) {
    const char c = text[i];
    if (quote != 0) {
      if (c == '\\' && i + 1 < text.size()) { current += c; current += text[++i]; continue; }
      if (c == quote) quote = 0;
    } else if (c == '"' || c == '\'') {
      quote = c;
    } else if (c == '(') {
      ++depth;
    } else if (c == ')') {
      depth = std::max(0, depth - 1);
    } else if (c == separator && depth == 0) {
      flush();
      continue;
    }
    current += c;
  }
  flush();
  return pieces;
}

}  // namespace stereo
