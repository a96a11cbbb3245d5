// Spec and config files in JSON: the toolkit's one JSON reader (stereo/base/json.h) turned into
// the Node tree the YAML reader also produces, with 'path':LINE:COL errors.
#include <string>

#include "spec/mini_yaml.h"
#include "spec/spec_reader.h"
#include "stereo/base/json.h"

namespace stereo::spec_file {
namespace {

Node ToNode(const json::Value& v) {
  Node node;
  node.offset = v.offset;
  switch (v.kind) {
    case json::Value::Kind::kNull: break;
    case json::Value::Kind::kBool:
      node.kind = Node::Kind::kScalar;
      node.scalar = v.boolean ? "true" : "false";
      break;
    case json::Value::Kind::kNumber:
      node.kind = Node::Kind::kScalar;
      node.scalar = v.string;  // as written
      break;
    case json::Value::Kind::kString:
      node.kind = Node::Kind::kScalar;
      node.quoted = true;
      node.scalar = v.string;
      break;
    case json::Value::Kind::kArray:
      node.kind = Node::Kind::kSequence;
      for (const json::Value& item : v.array) node.items.push_back(ToNode(item));
      break;
    case json::Value::Kind::kObject:
      node.kind = Node::Kind::kMap;
      for (size_t i = 0; i < v.object.size(); ++i) {
        Node key;
        key.kind = Node::Kind::kScalar;
        key.quoted = true;
        key.offset = v.key_offsets[i];
        key.scalar = v.object[i].first;
        node.keys.push_back(std::move(key));
        node.items.push_back(ToNode(v.object[i].second));
      }
      break;
  }
  return node;
}

// The spec readers' byte checks (control characters, lone CRs) and positions around json::Parse.
class JsonReader : internal::Reader {
 public:
  using Reader::Reader;

  Node Document() {
    CheckBytes();
    json::ParseOptions options;
    options.max_depth = kMaxDepth;
    options.allow_bom = true;
    options.describe_offset = [this](size_t at) { return Here(at); };
    try {
      return ToNode(json::Parse(text_, options));
    } catch (const json::SyntaxError& e) {
      Fail(e.offset(), e.detail());
    }
  }
};

}  // namespace

Node ParseJson(const std::string& text, const std::string& path) { return JsonReader(text, path).Document(); }

}  // namespace stereo::spec_file
