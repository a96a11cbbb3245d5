// Private to the spec-file readers (mini_json.cc, mini_yaml.cc): what both share, i.e. the
// text, a cursor, positioned errors, the byte and depth checks and duplicate-key detection.
#pragma once

#include <map>
#include <string>

#include "spec/mini_yaml.h"
#include "stereo/base/error.h"
#include "stereo/base/json.h"

namespace stereo::spec_file::internal {

using Kind = Node::Kind;

// For messages (the JSON reader's rules, so both formats word them alike).
using json::CharName;
inline std::string Quoted(const std::string& s) { return json::QuotedForMessage(s); }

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

}  // namespace stereo::spec_file::internal
