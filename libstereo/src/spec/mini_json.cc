// The JSON reader of spec files (RFC 8259: no comments, no trailing commas, keys are strings).
#include <map>
#include <string>

#include "spec/mini_yaml.h"
#include "spec/spec_reader.h"

namespace stereo::spec_file {
namespace {

using internal::CharName;
using internal::Kind;
using internal::Quoted;
using internal::Reader;

class JsonReader : Reader {
 public:
  using Reader::Reader;

  Node Document() {
    CheckBytes();
    SkipSpace();
    if (AtEnd()) Fail(pos_, "expected a JSON value");
    Node root = Value(0);
    SkipSpace();
    if (!AtEnd()) Fail(pos_, "expected end of file after the top-level value, found " + CharName(Peek()));
    return root;
  }

 private:
  void SkipSpace() {
    while (Peek() == ' ' || Peek() == '\t' || Peek() == '\n' || Peek() == '\r') ++pos_;
  }

  Node Value(int depth) {
    const char c = Peek();
    if (c == '{') return Object(depth);
    if (c == '[') return Array(depth);
    Node node;
    node.offset = pos_;
    if (c == '"') {
      node.kind = Kind::kScalar;
      node.quoted = true;
      node.scalar = String();
    } else if (c == '-' || (c >= '0' && c <= '9')) {
      node.kind = Kind::kScalar;
      node.scalar = Number();
    } else if (Literal("true") || Literal("false")) {
      node.kind = Kind::kScalar;
      node.scalar = c == 't' ? "true" : "false";
    } else if (!Literal("null")) {
      Fail(pos_, AtEnd() ? "unexpected end of file; expected a value"
                         : "expected a value (object, array, string, number, true, false or null), found " +
                               CharName(c));
    }
    return node;
  }

  bool Literal(const char* word) {
    const std::string w(word);
    if (text_.compare(pos_, w.size(), w) != 0) return false;
    pos_ += w.size();
    return true;
  }

  Node Object(int depth) {
    CheckDepth(depth, pos_);
    Node node;
    node.kind = Kind::kMap;
    node.offset = pos_++;
    std::map<std::string, size_t> seen;
    SkipSpace();
    if (Peek() == '}') { ++pos_; return node; }
    for (;;) {
      SkipSpace();
      if (Peek() != '"') {
        if (Peek() == '}') Fail(pos_, "trailing comma before '}' (not allowed in JSON)");
        Fail(pos_, AtEnd() ? "unexpected end of file; expected a key to continue the object opened at " + Here(node.offset)
                           : "expected a key in double quotes, found " + CharName(Peek()));
      }
      Node key;
      key.kind = Kind::kScalar;
      key.quoted = true;
      key.offset = pos_;
      key.scalar = String();
      SkipSpace();
      if (Peek() != ':') Fail(pos_, "expected ':' after the key " + Quoted(key.scalar));
      ++pos_;
      SkipSpace();
      Node value = Value(depth + 1);
      AddEntry(&node, &seen, std::move(key), std::move(value));
      SkipSpace();
      if (Peek() == ',') { ++pos_; continue; }
      if (Peek() == '}') { ++pos_; return node; }
      Fail(pos_, (AtEnd() ? std::string("unexpected end of file") : "found " + CharName(Peek())) +
                     "; expected ',' or '}' to close the object opened at " + Here(node.offset));
    }
  }

  Node Array(int depth) {
    CheckDepth(depth, pos_);
    Node node;
    node.kind = Kind::kSequence;
    node.offset = pos_++;
    SkipSpace();
    if (Peek() == ']') { ++pos_; return node; }
    for (;;) {
      SkipSpace();
      if (Peek() == ']') Fail(pos_, "trailing comma before ']' (not allowed in JSON)");
      node.items.push_back(Value(depth + 1));
      SkipSpace();
      if (Peek() == ',') { ++pos_; continue; }
      if (Peek() == ']') { ++pos_; return node; }
      Fail(pos_, (AtEnd() ? std::string("unexpected end of file") : "found " + CharName(Peek())) +
                     "; expected ',' or ']' to close the array opened at " + Here(node.offset));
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

  std::string String() {
    const size_t open = pos_++;
    std::string out;
    for (;;) {
      if (AtEnd() || IsLineBreak(pos_)) Fail(open, "unterminated string (a JSON string ends on its own line)");
      const char c = text_[pos_];
      if (c == '"') { ++pos_; return out; }
      if (c == '\t') Fail(pos_, "tab inside a string (write it as \\t)");
      if (c != '\\') { out += c; ++pos_; continue; }
      const size_t escape = pos_++;
      const char e = Peek();
      ++pos_;
      switch (e) {
        case '"': out += '"'; break;
        case '\\': out += '\\'; break;
        case '/': out += '/'; break;
        case 'b': out += '\b'; break;
        case 'f': out += '\f'; break;
        case 'n': out += '\n'; break;
        case 'r': out += '\r'; break;
        case 't': out += '\t'; break;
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
        default:
          Fail(escape, "unknown escape \\" + std::string(AtEnd() || IsLineBreak(escape + 1) ? "" : std::string(1, e)) +
                           " (expected \\\" \\\\ \\/ \\b \\f \\n \\r \\t or \\uXXXX)");
      }
    }
  }

  bool Digit() const { return Peek() >= '0' && Peek() <= '9'; }

  std::string Number() {
    const size_t start = pos_;
    if (Peek() == '-') ++pos_;
    if (!Digit()) Fail(pos_, "expected a digit in the number");
    if (Peek() == '0') {
      ++pos_;
      if (Digit()) Fail(start, "leading zeros are not allowed in JSON numbers");
    } else {
      while (Digit()) ++pos_;
    }
    if (Peek() == '.') {
      ++pos_;
      if (!Digit()) Fail(pos_, "expected a digit after '.' in the number");
      while (Digit()) ++pos_;
    }
    if (Peek() == 'e' || Peek() == 'E') {
      ++pos_;
      if (Peek() == '+' || Peek() == '-') ++pos_;
      if (!Digit()) Fail(pos_, "expected a digit in the exponent");
      while (Digit()) ++pos_;
    }
    return text_.substr(start, pos_ - start);
  }
};

}  // namespace

Node ParseJson(const std::string& text, const std::string& path) { return JsonReader(text, path).Document(); }

}  // namespace stereo::spec_file
