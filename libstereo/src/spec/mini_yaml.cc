// The YAML-subset reader of spec files, plus Node::Find and Where() (mini_yaml.h).
#include "spec/mini_yaml.h"

#include <algorithm>
#include <map>
#include <string>

#include "spec/spec_reader.h"

namespace stereo::spec_file {
namespace {

using internal::CharName;
using internal::Kind;
using internal::Quoted;
using internal::Reader;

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

Node ParseYaml(const std::string& text, const std::string& path) { return YamlReader(text, path).Document(); }

}  // namespace stereo::spec_file
