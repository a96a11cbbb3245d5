#include "spec/mini_yaml.h"

#include <algorithm>
#include <cstdio>
#include <map>

#include "stereo/core/error.h"

namespace stereo::spec_file {
namespace {

using Kind = Node::Kind;

// A value quoted for a message, cut short so that a hostile file cannot make huge messages.
std::string Quoted(const std::string& s) {
  return "'" + (s.size() <= 40 ? s : s.substr(0, 40) + "...") + "'";
}

std::string CharName(char c) {
  if (c == '\n' || c == '\r') return "end of line";
  if (static_cast<unsigned char>(c) < 0x20 || c == 0x7f) {
    char buffer[16];
    std::snprintf(buffer, sizeof(buffer), "0x%02X", static_cast<unsigned>(static_cast<unsigned char>(c)));
    return buffer;
  }
  return std::string("'") + c + "'";
}

// What both readers share: the text, a cursor, and positioned errors.
class Reader {
 public:
  Reader(const std::string& text, const std::string& path) : text_(text), path_(path) {}

 protected:

  [[noreturn]] void Fail(size_t at, const std::string& what) const {
    throw FormatError(Where(text_, path_, at) + ": " + what);
  }
  bool AtEnd() const { return pos_ >= text_.size(); }
  char Peek(size_t ahead = 0) const { return pos_ + ahead < text_.size() ? text_[pos_ + ahead] : '\0'; }
  bool IsLineBreak(size_t p) const { return p < text_.size() && (text_[p] == '\n' || text_[p] == '\r'); }
  // Consumes "\n" or "\r\n" at pos_ (CheckBytes() made sure every '\r' is followed by '\n').
  void ConsumeLineBreak() {
    if (text_[pos_] == '\r') ++pos_;
    ++pos_;
    line_start_ = pos_;
  }
  std::string Here(size_t at) const { return Where(text_, path_, at).substr(path_.size() + 3); }

  // Rejects control characters (other than tab, CR, LF) and lone CRs up front, so that the
  // grammars never see them; skips a UTF-8 byte order mark.
  void CheckBytes() {
    for (size_t i = 0; i < text_.size(); ++i) {
      const unsigned char c = static_cast<unsigned char>(text_[i]);
      if ((c < 0x20 && c != '\t' && c != '\n' && c != '\r') || c == 0x7f) {
        Fail(i, "control character " + CharName(text_[i]) + " is not allowed in a spec file");
      }
      if (c == '\r' && (i + 1 >= text_.size() || text_[i + 1] != '\n')) {
        Fail(i, "carriage return without a line feed (expected \\n or \\r\\n line ends)");
      }
    }
    if (text_.compare(0, 3, "\xEF\xBB\xBF") == 0) pos_ = line_start_ = 3;
  }

  void CheckDepth(int depth, size_t at) const {
    if (depth >= kMaxDepth) {
      Fail(at, "nesting is deeper than " + std::to_string(kMaxDepth) + " levels");
    }
  }

  // Adds key: value to `map`, failing on a duplicate key. `seen` maps each key of this map to its
  // offset, so that a map with many keys costs O(n log n), not O(n^2).
  void AddEntry(Node* map, std::map<std::string, size_t>* seen, Node key, Node value) const {
    const auto [it, inserted] = seen->emplace(key.scalar, key.offset);
    if (!inserted) {
      Fail(key.offset, "duplicate key " + Quoted(key.scalar) + " (first at " + Here(it->second) + ")");
    }
    map->keys.push_back(std::move(key));
    map->items.push_back(std::move(value));
  }

  const std::string& text_;
  const std::string& path_;
  size_t pos_ = 0;
  size_t line_start_ = 0;
};

// ---------------------------------------------------------------------------------------------
// JSON, RFC 8259: no comments, no trailing commas, keys are strings.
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

// ---------------------------------------------------------------------------------------------
// The YAML subset (see spec.h). Block structure is parsed line by line: after each block node the
// cursor sits on the first character of the next content line (or at the end of the file), and
// that line's indentation decides who continues.
class YamlReader : Reader {
 public:
  using Reader::Reader;

  Node Document() {
    CheckBytes();
    int indent = SkipToContent();
    if (indent == 0 && Peek() == '%') {
      Directive();
      indent = SkipToContent();
    }
    if (indent == 0 && text_.compare(pos_, 3, "---") == 0 && Separated(pos_ + 3)) {
      pos_ += 3;
      EndLine();
      indent = SkipToContent();
    }
    if (indent < 0) return Node();  // nothing but comments
    Node root = BlockNode(indent, 0);
    if (!AtEnd()) Fail(pos_, "unexpected content after the top-level node (check the indentation)");
    return root;
  }

 private:
  // True when position p ends a token: end of file, end of line, space or tab.
  bool Separated(size_t p) const {
    return p >= text_.size() || IsLineBreak(p) || text_[p] == ' ' || text_[p] == '\t';
  }
  int Indent() const { return AtEnd() ? -1 : static_cast<int>(pos_ - line_start_); }
  bool AtSequenceDash() const { return Peek() == '-' && Separated(pos_ + 1); }

  void Directive() {
    const size_t start = pos_;
    if (text_.compare(pos_, 5, "%YAML") != 0 || (Peek(5) != ':' && Peek(5) != ' ')) {
      Fail(start, "only a '%YAML:1.0' or '%YAML 1.2' directive is allowed");
    }
    pos_ += 6;
    const size_t version = pos_;
    while ((Peek() >= '0' && Peek() <= '9') || Peek() == '.') ++pos_;
    const std::string v = text_.substr(version, pos_ - version);
    if (v != "1.0" && v != "1.1" && v != "1.2") Fail(version, "expected YAML version 1.0, 1.1 or 1.2");
    EndLine();
  }

  // From the start of a line: skips blank and comment-only lines; leaves pos_ on the first
  // character of the next content line and returns its indentation, or -1 at the end of file.
  int SkipToContent() {
    for (;;) {
      if (AtEnd()) return -1;
      size_t p = pos_;
      while (p < text_.size() && text_[p] == ' ') ++p;
      size_t q = p;
      while (q < text_.size() && (text_[q] == ' ' || text_[q] == '\t')) ++q;
      if (q < text_.size() && !IsLineBreak(q) && text_[q] != '#') {
        if (q != p) Fail(p, "tab in indentation (indent with spaces only)");
        pos_ = p;
        return static_cast<int>(pos_ - line_start_);
      }
      pos_ = q;
      while (!AtEnd() && !IsLineBreak(pos_)) ++pos_;  // a comment
      if (!AtEnd()) ConsumeLineBreak();
    }
  }

  // After a node on this line: allows spaces and a comment, then consumes the line break.
  void EndLine() {
    while (Peek() == ' ' || Peek() == '\t') ++pos_;
    if (Peek() == '#') {
      if (pos_ != line_start_ && text_[pos_ - 1] != ' ' && text_[pos_ - 1] != '\t') {
        Fail(pos_, "a comment needs a space before '#'");
      }
      while (!AtEnd() && !IsLineBreak(pos_)) ++pos_;
    }
    if (AtEnd()) return;
    if (!IsLineBreak(pos_)) Fail(pos_, "expected end of line, found " + CharName(Peek()));
    ConsumeLineBreak();
  }

  // A block node whose first character is at pos_, in column `column` (0-based). Returns with
  // the cursor on the next content line.
  Node BlockNode(int column, int depth) {
    if (AtSequenceDash()) return BlockSequence(column, depth);
    if (Peek() == '{' || Peek() == '[') {
      Node node = FlowNode(depth);
      EndLine();
      SkipToContent();
      return node;
    }
    Node scalar = Scalar(/*flow=*/false);
    if (AtMappingColon()) return BlockMapping(column, depth, std::move(scalar));
    EndLine();
    SkipToContent();
    return scalar;
  }

  // Moves to the ':' that makes the scalar just read a key (spaces before it are allowed).
  bool AtMappingColon() {
    size_t p = pos_;
    while (p < text_.size() && (text_[p] == ' ' || text_[p] == '\t')) ++p;
    if (p < text_.size() && text_[p] == ':' && Separated(p + 1)) {
      pos_ = p;
      return true;
    }
    return false;
  }

  Node BlockSequence(int column, int depth) {
    CheckDepth(depth, pos_);
    Node seq;
    seq.kind = Kind::kSequence;
    seq.offset = pos_;
    for (;;) {
      const size_t dash = pos_++;
      while (Peek() == ' ') ++pos_;
      if (Peek() == '\t') Fail(pos_, "tab after '-' (separate with spaces only)");
      if (AtEnd() || IsLineBreak(pos_) || Peek() == '#') {
        EndLine();
        const int next = SkipToContent();
        if (next > column) {
          seq.items.push_back(BlockNode(next, depth + 1));
        } else {
          Node null;
          null.offset = dash;
          seq.items.push_back(null);
        }
      } else {
        seq.items.push_back(BlockNode(Indent(), depth + 1));
      }
      const int next = Indent();
      if (next == column && AtSequenceDash()) continue;
      if (next > column) Fail(pos_, "bad indentation: expected '- ' at column " + std::to_string(column + 1) + " or less indentation");
      return seq;
    }
  }

  // `key` has been read and pos_ is on its ':'.
  Node BlockMapping(int column, int depth, Node key) {
    CheckDepth(depth, key.offset);
    Node map;
    map.kind = Kind::kMap;
    map.offset = key.offset;
    std::map<std::string, size_t> seen;
    for (;;) {
      ++pos_;  // ':'
      while (Peek() == ' ' || Peek() == '\t') ++pos_;
      Node value;
      value.offset = pos_;
      if (AtEnd() || IsLineBreak(pos_) || Peek() == '#') {
        EndLine();
        const int next = SkipToContent();
        if (next > column) {
          value = BlockNode(next, depth + 1);
        } else if (next == column && AtSequenceDash()) {
          value = BlockSequence(column, depth + 1);  // "key:\n- item" (same indentation)
        }
      } else if (AtSequenceDash()) {
        Fail(pos_, "a block sequence cannot start on its key's line (put each '- item' on its own line)");
      } else if (Peek() == '{' || Peek() == '[') {
        value = FlowNode(depth + 1);
        EndLine();
        SkipToContent();
      } else {
        value = Scalar(/*flow=*/false);
        if (AtMappingColon()) {
          Fail(pos_, "unexpected ':' (a value cannot be another 'key: value' on the same line; quote it or nest it below)");
        }
        EndLine();
        SkipToContent();
      }
      AddEntry(&map, &seen, std::move(key), std::move(value));
      const int next = Indent();
      if (next < column) return map;  // also the end of file (-1)
      if (next > column) Fail(pos_, "bad indentation: expected a key at column " + std::to_string(column + 1) + " or less indentation");
      if (AtSequenceDash()) Fail(pos_, "expected a key at this indentation, found a '- ' sequence item");
      if (Peek() == '{' || Peek() == '[') Fail(pos_, "expected a key, found " + CharName(Peek()));
      key = Scalar(/*flow=*/false);
      if (!AtMappingColon()) Fail(pos_, "expected ':' after the key " + Quoted(key.scalar));
    }
  }

  Node FlowNode(int depth) {
    if (Peek() == '{') return FlowMapping(depth);
    if (Peek() == '[') return FlowSequence(depth);
    return Scalar(/*flow=*/true);
  }

  // Inside flow collections line breaks and comments are whitespace.
  void SkipFlowSpace() {
    for (;;) {
      if (Peek() == ' ' || Peek() == '\t') {
        ++pos_;
      } else if (IsLineBreak(pos_)) {
        ConsumeLineBreak();
      } else if (Peek() == '#' && pos_ > 0 &&
                 (text_[pos_ - 1] == ' ' || text_[pos_ - 1] == '\t' || text_[pos_ - 1] == '\n')) {
        while (!AtEnd() && !IsLineBreak(pos_)) ++pos_;
      } else {
        return;
      }
    }
  }

  std::string Unclosed(char close, size_t open) const {
    return (AtEnd() ? std::string("unexpected end of file") : "found " + CharName(Peek())) + "; expected ',' or '" +
           close + "' to close the '" + text_[open] + "' at " + Here(open);
  }

  Node FlowMapping(int depth) {
    CheckDepth(depth, pos_);
    Node map;
    map.kind = Kind::kMap;
    map.offset = pos_++;
    std::map<std::string, size_t> seen;
    for (;;) {
      SkipFlowSpace();
      if (Peek() == '}') { ++pos_; return map; }  // empty, or after a trailing comma (YAML allows it)
      if (AtEnd()) Fail(pos_, Unclosed('}', map.offset));
      if (Peek() == '{' || Peek() == '[') Fail(pos_, "expected a key, found " + CharName(Peek()));
      Node key = Scalar(/*flow=*/true);
      SkipFlowSpace();
      if (Peek() != ':') Fail(pos_, "expected ':' after the key " + Quoted(key.scalar));
      if (!key.quoted && !Separated(pos_ + 1) && Peek(1) != ',' && Peek(1) != '}' && Peek(1) != '\0') {
        Fail(pos_, "expected a space after ':'");
      }
      ++pos_;
      SkipFlowSpace();
      Node value;
      value.offset = pos_;
      if (Peek() != ',' && Peek() != '}') value = FlowNode(depth + 1);
      AddEntry(&map, &seen, std::move(key), std::move(value));
      SkipFlowSpace();
      if (Peek() == ',') { ++pos_; continue; }
      if (Peek() == '}') { ++pos_; return map; }
      Fail(pos_, Unclosed('}', map.offset));
    }
  }

  Node FlowSequence(int depth) {
    CheckDepth(depth, pos_);
    Node seq;
    seq.kind = Kind::kSequence;
    seq.offset = pos_++;
    for (;;) {
      SkipFlowSpace();
      if (Peek() == ']') { ++pos_; return seq; }
      if (AtEnd()) Fail(pos_, Unclosed(']', seq.offset));
      seq.items.push_back(FlowNode(depth + 1));
      SkipFlowSpace();
      if (Peek() == ',') { ++pos_; continue; }
      if (Peek() == ']') { ++pos_; return seq; }
      Fail(pos_, Unclosed(']', seq.offset));
    }
  }

  // A plain, 'single' or "double" quoted scalar at pos_ (which is not whitespace).
  Node Scalar(bool flow) {
    Node node;
    node.kind = Kind::kScalar;
    node.offset = pos_;
    const char c = Peek();
    if (c == '"' || c == '\'') {
      node.quoted = true;
      node.scalar = c == '"' ? DoubleQuoted() : SingleQuoted();
      return node;
    }
    if (AtEnd() || IsLineBreak(pos_)) Fail(pos_, "expected a value, found end of " + std::string(AtEnd() ? "file" : "line"));
    switch (c) {
      case '&': case '*': Fail(pos_, "anchors and aliases (& *) are not supported");
      case '!': Fail(pos_, "tags (!) are not supported");
      case '|': case '>': Fail(pos_, "block scalars (| >) are not supported; use a quoted string");
      case '?': Fail(pos_, "explicit keys (?) are not supported");
      case ':': Fail(pos_, "expected a key before ':'");
      case ',': case ']': case '}': case '[': case '{': case '#': case '%': case '@': case '`':
        Fail(pos_, "unexpected " + CharName(c) + " (quote text that starts with it)");
      default: break;
    }
    size_t end = pos_;
    while (end < text_.size() && !IsLineBreak(end)) {
      const char d = text_[end];
      if (d == ':' && (flow || Separated(end + 1))) break;
      if (d == '#' && (text_[end - 1] == ' ' || text_[end - 1] == '\t')) break;
      if (flow && (d == ',' || d == '[' || d == ']' || d == '{' || d == '}')) break;
      ++end;
    }
    size_t last = end;
    while (last > pos_ && (text_[last - 1] == ' ' || text_[last - 1] == '\t')) --last;
    node.scalar = text_.substr(pos_, last - pos_);
    pos_ = last;
    return node;
  }

  std::string DoubleQuoted() {
    const size_t open = pos_++;
    std::string out;
    for (;;) {
      if (AtEnd() || IsLineBreak(pos_)) Fail(open, "unterminated double-quoted string (it must end on its own line)");
      const char c = text_[pos_];
      if (c == '"') { ++pos_; return out; }
      if (c != '\\') { out += c; ++pos_; continue; }
      const size_t escape = pos_++;
      switch (Peek()) {
        case '"': out += '"'; break;
        case '\\': out += '\\'; break;
        case '/': out += '/'; break;
        case 'n': out += '\n'; break;
        case 't': out += '\t'; break;
        case 'r': out += '\r'; break;
        default: Fail(escape, "unknown escape in a double-quoted string (expected \\\" \\\\ \\/ \\n \\t or \\r)");
      }
      ++pos_;
    }
  }

  std::string SingleQuoted() {
    const size_t open = pos_++;
    std::string out;
    for (;;) {
      if (AtEnd() || IsLineBreak(pos_)) Fail(open, "unterminated single-quoted string (it must end on its own line)");
      const char c = text_[pos_++];
      if (c != '\'') { out += c; continue; }
      if (Peek() != '\'') return out;
      out += '\'';
      ++pos_;
    }
  }
};

}  // namespace

const Node* Node::Find(const std::string& key) const {
  for (size_t i = 0; i < keys.size(); ++i) {
    if (keys[i].scalar == key) return &items[i];
  }
  return nullptr;
}

std::string Where(const std::string& text, const std::string& path, size_t offset) {
  offset = std::min(offset, text.size());
  size_t line = 1, line_start = 0;
  for (size_t i = 0; i < offset; ++i) {
    if (text[i] == '\n') { ++line; line_start = i + 1; }
  }
  return "'" + path + "':" + std::to_string(line) + ":" + std::to_string(offset - line_start + 1);
}

Node ParseJson(const std::string& text, const std::string& path) { return JsonReader(text, path).Document(); }
Node ParseYaml(const std::string& text, const std::string& path) { return YamlReader(text, path).Document(); }

}  // namespace stereo::spec_file
