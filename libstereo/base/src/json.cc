// The strict JSON reader and writer (json.h). Messages say what was found and what was expected
// at that point, so that a spec-file user reading 'p.json':3:7 knows what to type.
#include "stereo/base/json.h"

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <iterator>
#include <map>
#include <utility>

namespace stereo::json {
namespace {

// The two-character escapes of RFC 8259: the letter after '\\' and the character it stands for.
constexpr std::pair<char, char> kEscapes[] = {{'"', '"'}, {'\\', '\\'}, {'/', '/'},  {'b', '\b'},
                                              {'f', '\f'}, {'n', '\n'},   {'r', '\r'}, {'t', '\t'}};

// The character `letter` stands for after a backslash, or nullptr ('u' and unknown letters).
const char* Unescape(char letter) {
  for (const auto& e : kEscapes) {
    if (e.first == letter) return &e.second;
  }
  return nullptr;
}

class Parser {
 public:
  Parser(const std::string& text, const ParseOptions& options) : text_(text), options_(options) {}

  Value Document() {
    if (options_.max_depth < 1) throw InvalidArgument("json::ParseOptions: max_depth must be >= 1");
    if (options_.allow_bom && text_.compare(0, 3, "\xEF\xBB\xBF") == 0) pos_ = 3;
    SkipSpace();
    if (AtEnd()) Fail(pos_, "expected a JSON value");
    Value root = ParseValue(0);
    SkipSpace();
    if (!AtEnd()) Fail(pos_, "expected end of file after the top-level value, found trailing " + CharName(Peek()));
    return root;
  }

 private:
  [[noreturn]] void Fail(size_t at, const std::string& what) const { throw SyntaxError(at, what); }
  std::string Describe(size_t at) const {
    return options_.describe_offset ? options_.describe_offset(at) : "byte " + std::to_string(at);
  }
  bool AtEnd() const { return pos_ >= text_.size(); }
  char Peek(size_t ahead = 0) const { return pos_ + ahead < text_.size() ? text_[pos_ + ahead] : '\0'; }
  bool Digit() const { return Peek() >= '0' && Peek() <= '9'; }
  void SkipSpace() {
    while (Peek() == ' ' || Peek() == '\t' || Peek() == '\n' || Peek() == '\r') ++pos_;
  }
  bool Literal(const char* word) {
    const std::string w(word);
    if (text_.compare(pos_, w.size(), w) != 0) return false;
    pos_ += w.size();
    return true;
  }
  void CheckDepth(int depth) const {
    if (depth >= options_.max_depth) {
      Fail(pos_, "nesting is deeper than " + std::to_string(options_.max_depth) + " levels");
    }
  }

  Value ParseValue(int depth) {
    const char c = Peek();
    if (c == '{') return ParseObject(depth);
    if (c == '[') return ParseArray(depth);
    Value v;
    v.offset = pos_;
    if (c == '"') {
      v.kind = Value::Kind::kString;
      v.string = ParseString();
    } else if (c == '-' || (c >= '0' && c <= '9')) {
      ParseNumber(&v);
    } else if (Literal("true") || Literal("false")) {
      v.kind = Value::Kind::kBool;
      v.boolean = c == 't';
    } else if (!Literal("null")) {
      Fail(pos_, AtEnd() ? "unexpected end of file; expected a value"
                         : "expected a value (object, array, string, number, true, false or null), found " +
                               CharName(c));
    }
    return v;
  }

  Value ParseObject(int depth) {
    CheckDepth(depth);
    Value v;
    v.kind = Value::Kind::kObject;
    v.offset = pos_++;
    std::map<std::string, size_t> seen;  // key -> offset: O(n log n) duplicate detection
    SkipSpace();
    if (Peek() == '}') { ++pos_; return v; }
    for (;;) {
      SkipSpace();
      if (Peek() != '"') {
        if (Peek() == '}') Fail(pos_, "trailing comma before '}' (not allowed in JSON)");
        Fail(pos_, AtEnd() ? "unexpected end of file; expected a key to continue the object opened at " + Describe(v.offset)
                           : "expected a key in double quotes, found " + CharName(Peek()));
      }
      const size_t key_offset = pos_;
      std::string key = ParseString();
      const auto [it, inserted] = seen.emplace(key, key_offset);
      if (!inserted) {
        Fail(key_offset, "duplicate key " + QuotedForMessage(key) + " (first at " + Describe(it->second) + ")");
      }
      SkipSpace();
      if (Peek() != ':') Fail(pos_, "expected ':' after the key " + QuotedForMessage(key));
      ++pos_;
      SkipSpace();
      Value item = ParseValue(depth + 1);
      v.object.emplace_back(std::move(key), std::move(item));
      v.key_offsets.push_back(key_offset);
      SkipSpace();
      if (Peek() == ',') { ++pos_; continue; }
      if (Peek() == '}') { ++pos_; return v; }
      Fail(pos_, (AtEnd() ? std::string("unexpected end of file") : "found " + CharName(Peek())) +
                     "; expected ',' or '}' to close the object opened at " + Describe(v.offset));
    }
  }

  Value ParseArray(int depth) {
    CheckDepth(depth);
    Value v;
    v.kind = Value::Kind::kArray;
    v.offset = pos_++;
    SkipSpace();
    if (Peek() == ']') { ++pos_; return v; }
    for (;;) {
      SkipSpace();
      if (Peek() == ']') Fail(pos_, "trailing comma before ']' (not allowed in JSON)");
      v.array.push_back(ParseValue(depth + 1));
      SkipSpace();
      if (Peek() == ',') { ++pos_; continue; }
      if (Peek() == ']') { ++pos_; return v; }
      Fail(pos_, (AtEnd() ? std::string("unexpected end of file") : "found " + CharName(Peek())) +
                     "; expected ',' or ']' to close the array opened at " + Describe(v.offset));
    }
  }

  static int Hex(char c) {
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    if (c >= 'A' && c <= 'F') return c - 'A' + 10;
    return -1;
  }

  unsigned Hex4() {
    unsigned value = 0;
    for (int i = 0; i < 4; ++i) {
      const int h = Hex(Peek());
      if (h < 0) Fail(pos_, "expected 4 hex digits after \\u");
      value = value * 16 + static_cast<unsigned>(h);
      ++pos_;
    }
    return value;
  }

  static void AppendUtf8(unsigned cp, std::string* out) {
    if (cp < 0x80) {
      *out += static_cast<char>(cp);
    } else if (cp < 0x800) {
      *out += static_cast<char>(0xC0 | (cp >> 6));
      *out += static_cast<char>(0x80 | (cp & 0x3F));
    } else if (cp < 0x10000) {
      *out += static_cast<char>(0xE0 | (cp >> 12));
      *out += static_cast<char>(0x80 | ((cp >> 6) & 0x3F));
      *out += static_cast<char>(0x80 | (cp & 0x3F));
    } else {
      *out += static_cast<char>(0xF0 | (cp >> 18));
      *out += static_cast<char>(0x80 | ((cp >> 12) & 0x3F));
      *out += static_cast<char>(0x80 | ((cp >> 6) & 0x3F));
      *out += static_cast<char>(0x80 | (cp & 0x3F));
    }
  }

  std::string ParseString() {
    const size_t open = pos_++;
    std::string out;
    for (;;) {
      if (AtEnd() || Peek() == '\n' || Peek() == '\r') {
        Fail(open, "unterminated string (a JSON string ends on its own line)");
      }
      const char c = text_[pos_];
      if (c == '"') { ++pos_; return out; }
      if (c == '\t') Fail(pos_, "control character 0x09 (tab) inside a string (write it as \\t)");
      if (static_cast<unsigned char>(c) < 0x20) {
        Fail(pos_, "control character " + CharName(c) + " inside a string (write it as a \\u escape)");
      }
      if (c != '\\') { out += c; ++pos_; continue; }
      const size_t escape = pos_++;
      const char e = Peek();
      ++pos_;
      if (const char* decoded = Unescape(e)) {
        out += *decoded;
        continue;
      }
      switch (e) {
        case 'u': {
          unsigned cp = Hex4();
          if (cp >= 0xDC00 && cp <= 0xDFFF) Fail(escape, "unpaired low surrogate in \\u escape");
          if (cp >= 0xD800 && cp <= 0xDBFF) {
            if (Peek() != '\\' || Peek(1) != 'u') Fail(escape, "high surrogate in \\u escape without a low one");
            pos_ += 2;
            const unsigned low = Hex4();
            if (low < 0xDC00 || low > 0xDFFF) Fail(escape, "high surrogate in \\u escape without a low one");
            cp = 0x10000 + ((cp - 0xD800) << 10) + (low - 0xDC00);
          }
          AppendUtf8(cp, &out);
          break;
        }
        default: {
          const bool printable = escape + 1 < text_.size() && static_cast<unsigned char>(e) >= 0x20;
          Fail(escape, "unknown escape \\" + (printable ? std::string(1, e) : std::string()) +
                           " (expected \\\" \\\\ \\/ \\b \\f \\n \\r \\t or \\uXXXX)");
        }
      }
    }
  }

  void ParseNumber(Value* v) {
    const size_t start = pos_;
    bool integer = true;
    if (Peek() == '-') ++pos_;
    if (!Digit()) Fail(pos_, "expected a digit in the number");
    if (Peek() == '0') {
      ++pos_;
      if (Digit()) Fail(start, "leading zeros are not allowed in JSON numbers");
    } else {
      while (Digit()) ++pos_;
    }
    if (Peek() == '.') {
      integer = false;
      ++pos_;
      if (!Digit()) Fail(pos_, "expected a digit after '.' in the number");
      while (Digit()) ++pos_;
    }
    if (Peek() == 'e' || Peek() == 'E') {
      integer = false;
      ++pos_;
      if (Peek() == '+' || Peek() == '-') ++pos_;
      if (!Digit()) Fail(pos_, "expected a digit in the exponent");
      while (Digit()) ++pos_;
    }
    v->kind = Value::Kind::kNumber;
    v->string = text_.substr(start, pos_ - start);
    v->number = std::strtod(v->string.c_str(), nullptr);
    if (integer) {
      errno = 0;
      const long long parsed = std::strtoll(v->string.c_str(), nullptr, 10);
      v->is_integer = errno == 0;
      v->integer = parsed;
    }
  }

  const std::string& text_;
  const ParseOptions& options_;
  size_t pos_ = 0;
};

}  // namespace

const Value* Value::Find(const std::string& key) const {
  for (const auto& [k, v] : object) {
    if (k == key) return &v;
  }
  return nullptr;
}

Value Parse(const std::string& text, const ParseOptions& options) { return Parser(text, options).Document(); }

std::string CharName(char c) {
  if (c == '\n' || c == '\r') return "end of line";
  if (static_cast<unsigned char>(c) < 0x20 || c == 0x7f) {
    char buffer[16];
    std::snprintf(buffer, sizeof(buffer), "0x%02X", static_cast<unsigned>(static_cast<unsigned char>(c)));
    return buffer;
  }
  return std::string("'") + c + "'";
}

std::string QuotedForMessage(const std::string& s) {
  return "'" + (s.size() <= 40 ? s : s.substr(0, 40) + "...") + "'";
}

std::string Quote(const std::string& s) {
  std::string out = "\"";
  for (unsigned char c : s) {
    const auto escape = std::find_if(std::begin(kEscapes), std::end(kEscapes), [c](const auto& e) {
      return e.second == static_cast<char>(c) && e.first != '/';  // '/' needs no escape
    });
    if (escape != std::end(kEscapes)) {
      out += '\\';
      out += escape->first;
    } else if (c < 0x20 || c == 0x7f) {
      static const char* kHex = "0123456789abcdef";
      out += "\\u00";
      out.push_back(kHex[c >> 4]);
      out.push_back(kHex[c & 15]);
    } else {
      out.push_back(static_cast<char>(c));
    }
  }
  return out + "\"";
}

std::string Number(double v) {
  if (std::isnan(v)) return "\"nan\"";
  if (std::isinf(v)) return v > 0 ? "\"inf\"" : "\"-inf\"";
  char buffer[64];
  for (int precision = 6; precision <= 17; ++precision) {
    std::snprintf(buffer, sizeof(buffer), "%.*g", precision, v);
    if (std::strtod(buffer, nullptr) == v) break;
  }
  return buffer;
}

bool ReadNumber(const Value& v, double* out) {
  if (v.kind == Value::Kind::kNumber) {
    *out = v.number;
    return true;
  }
  if (v.kind != Value::Kind::kString) return false;
  if (v.string == "nan") *out = std::nan("");
  else if (v.string == "inf") *out = HUGE_VAL;
  else if (v.string == "-inf") *out = -HUGE_VAL;
  else return false;
  return true;
}

}  // namespace stereo::json
