// A small, strict reader for pipeline spec files: JSON (RFC 8259) and the YAML subset documented
// in stereo/core/spec.h. It replaces cv::FileStorage, whose YAML reader hangs or throws foreign
// exceptions on some malformed files (found by tests/fuzz/fuzz_spec.cc). Hostile input cannot
// hurt: the caller caps the file size, nesting is capped at kMaxDepth (so recursion is bounded),
// every loop consumes input, and every problem is a FormatError "'path':LINE:COL: what".
#pragma once

#include <cstddef>
#include <string>
#include <vector>

namespace stereo::spec_file {

constexpr size_t kMaxFileBytes = size_t{1} << 20;  // spec files are a few lines
constexpr int kMaxDepth = 32;                      // nested maps/sequences, flow or block

struct Node {
  enum class Kind { kNull, kScalar, kSequence, kMap };
  Kind kind = Kind::kNull;
  std::string scalar;    // kScalar: the text with quotes and escapes resolved
  bool quoted = false;   // kScalar: written quoted, so a string (never a number or boolean)
  size_t offset = 0;     // byte offset in the file where the node (or key) starts
  std::vector<Node> items;  // kSequence: the elements; kMap: the values, parallel to keys
  std::vector<Node> keys;   // kMap: the keys (scalar nodes, with their offsets), in file order

  // The value of `key` in a map, or nullptr.
  const Node* Find(const std::string& key) const;
};

// Parse the whole of `text` (the bytes of `path`, which is used in messages only). Throw
// FormatError naming the path, line and column of the first problem.
Node ParseJson(const std::string& text, const std::string& path);
Node ParseYaml(const std::string& text, const std::string& path);

// "'path':LINE:COL" for a byte offset into `text` (lines and columns count from 1; columns
// count bytes).
std::string Where(const std::string& text, const std::string& path, size_t offset);

}  // namespace stereo::spec_file
