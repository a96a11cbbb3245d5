// YAML/JSON spec files (schema in spec.h), parsed by our own strict reader (mini_yaml.h):
// cv::FileStorage hung forever on some malformed YAML, which a file given on the command line
// must never do.
#include <cctype>
#include <cerrno>
#include <cstdlib>
#include <fstream>

#include "spec/mini_yaml.h"
#include "stereo/core/spec.h"

namespace stereo {
namespace {

using spec_file::Node;
using Kind = Node::Kind;

std::string Lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

std::string Extension(const std::string& path) {
  const size_t slash = path.find_last_of('/');
  const size_t dot = path.find_last_of('.');
  if (dot == std::string::npos || (slash != std::string::npos && dot < slash)) return "";
  return Lower(path.substr(dot));
}

std::string Stem(const std::string& path) {
  const size_t slash = path.find_last_of('/');
  std::string base = slash == std::string::npos ? path : path.substr(slash + 1);
  const size_t dot = base.find_last_of('.');
  return dot == std::string::npos || dot == 0 ? base : base.substr(0, dot);
}

std::string Quoted(const std::string& s) {
  return "'" + (s.size() <= 40 ? s : s.substr(0, 40) + "...") + "'";
}

// YAML's null spellings; JSON's null is already Kind::kNull.
bool IsNull(const Node& node) {
  if (node.kind == Kind::kNull) return true;
  if (node.kind != Kind::kScalar || node.quoted) return false;
  return node.scalar == "null" || node.scalar == "Null" || node.scalar == "NULL" || node.scalar == "~";
}

bool IsIdentifier(const std::string& s) {
  if (s.empty() || std::isdigit(static_cast<unsigned char>(s[0]))) return false;
  for (char c : s) {
    if (!std::isalnum(static_cast<unsigned char>(c)) && c != '_') return false;
  }
  return true;
}

// Reads at most kMaxFileBytes + 1 bytes, so that a huge (or endless) file costs nothing.
std::string ReadBounded(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw IoError("cannot open pipeline spec file '" + path + "'");
  std::string content(spec_file::kMaxFileBytes + 1, '\0');
  in.read(&content[0], static_cast<std::streamsize>(content.size()));
  if (in.bad()) throw IoError("cannot read pipeline spec file '" + path + "'");
  content.resize(static_cast<size_t>(in.gcount()));
  if (content.size() > spec_file::kMaxFileBytes) {
    throw FormatError("'" + path + "' is larger than " + std::to_string(spec_file::kMaxFileBytes >> 20) +
                      " MiB; a pipeline spec file is a few lines");
  }
  return content;
}

class SchemaReader {
 public:
  SchemaReader(const std::string& text, const std::string& path) : text_(text), path_(path) {}

  [[noreturn]] void Fail(const Node& node, const std::string& what) const {
    throw FormatError(spec_file::Where(text_, path_, node.offset) + ": " + what);
  }

  // An option value as the text grammar would spell it; booleans become 1/0.
  std::string OptionText(const Node& value, const std::string& where, const std::string& key) const {
    if (value.kind != Kind::kScalar) {
      Fail(value, where + ": option " + Quoted(key) + " must be a number, string or boolean");
    }
    if (!value.quoted) {
      if (value.scalar == "true" || value.scalar == "True" || value.scalar == "TRUE") return "1";
      if (value.scalar == "false" || value.scalar == "False" || value.scalar == "FALSE") return "0";
    }
    return value.scalar;
  }

  StageSpec Stage(const Node& element, int index) const {
    const std::string where = "stages[" + std::to_string(index) + "]";
    StageSpec stage;
    const Node* options = nullptr;
    const Node* name = &element;
    if (element.kind == Kind::kMap && element.keys.size() == 1) {
      name = &element.keys[0];
      options = &element.items[0];
    } else if (element.kind != Kind::kScalar) {
      Fail(element, where + " must be a stage name or a one-key map {name: {option: value}}");
    }
    if (!IsIdentifier(name->scalar)) {
      Fail(*name, where + ": stage name " + Quoted(name->scalar) +
                      " must be an identifier (letters, digits and '_', not starting with a digit)");
    }
    stage.name = name->scalar;
    if (options == nullptr || IsNull(*options) ||
        (options->kind == Kind::kSequence && options->items.empty())) {
      return stage;
    }
    if (options->kind != Kind::kMap) {
      Fail(*options, where + " ('" + stage.name + "'): options must be a map {key: value, ...}");
    }
    for (size_t i = 0; i < options->keys.size(); ++i) {
      const Node& key = options->keys[i];
      if (!IsIdentifier(key.scalar)) {
        Fail(key, where + " ('" + stage.name + "'): option name " + Quoted(key.scalar) + " must be an identifier");
      }
      stage.options.emplace_back(key.scalar, OptionText(options->items[i], where + " ('" + stage.name + "')", key.scalar));
    }
    return stage;
  }

  std::optional<int> RangeKey(const Node& root, const char* key) const {
    const Node* node = root.Find(key);
    if (node == nullptr || IsNull(*node)) return std::nullopt;
    const std::string& s = node->scalar;
    const size_t digits = !s.empty() && s[0] == '-' ? 1 : 0;
    bool ok = node->kind == Kind::kScalar && !node->quoted && s.size() > digits && s.size() - digits <= 10 &&
              s.find_first_not_of("0123456789", digits) == std::string::npos;
    long value = 0;
    if (ok) {
      errno = 0;
      value = std::strtol(s.c_str(), nullptr, 10);
      ok = errno == 0 && value >= -2147483647L && value <= 2147483647L;
    }
    if (!ok) {
      Fail(*node, "'" + std::string(key) + "' must be an integer" +
                      (node->kind == Kind::kScalar ? ", got " + Quoted(s) : std::string()));
    }
    return static_cast<int>(value);
  }

 private:
  const std::string& text_;
  const std::string& path_;
};

}  // namespace

PipelineSpec LoadPipelineSpecFile(const std::string& path) {
  const std::string content = ReadBounded(path);
  const std::string ext = Extension(path);
  if (ext != ".json" && ext != ".yaml" && ext != ".yml") {
    throw InvalidArgument("pipeline spec file '" + path + "' must end in .yaml, .yml or .json");
  }
  const std::string empty = "'" + path + "' is empty; expected a map with a 'stages' list";
  if (content.find_first_not_of(" \t\r\n") == std::string::npos) throw FormatError(empty);

  const Node root = ext == ".json" ? spec_file::ParseJson(content, path) : spec_file::ParseYaml(content, path);
  const SchemaReader schema(content, path);
  if (root.kind == Kind::kNull) throw FormatError(empty);
  if (root.kind != Kind::kMap) schema.Fail(root, "top level must be a map with a 'stages' list");
  for (const Node& key : root.keys) {
    if (key.scalar != "stages" && key.scalar != "min_disp" && key.scalar != "max_disp") {
      schema.Fail(key, "unknown key " + Quoted(key.scalar) + " (expected stages, min_disp, max_disp)");
    }
  }

  const Node* stages = root.Find("stages");
  PipelineSpec parsed;
  try {
    if (stages != nullptr && stages->kind == Kind::kScalar && !IsNull(*stages)) {
      parsed = ParsePipelineSpec(stages->scalar);
    } else if (stages != nullptr && stages->kind == Kind::kSequence) {
      if (stages->items.empty()) schema.Fail(*stages, "'stages' is empty");
      PipelineSpec built;
      for (size_t i = 0; i < stages->items.size(); ++i) {
        built.stages.push_back(schema.Stage(stages->items[i], static_cast<int>(i)));
      }
      // Re-parse the canonical text so that every stage and option has a span to point at.
      parsed = ParsePipelineSpec(built.ToString());
    } else if (stages != nullptr && stages->kind == Kind::kMap) {
      schema.Fail(*stages, "'stages' must be a list of stages or a text spec, not a map");
    } else {
      schema.Fail(stages != nullptr ? *stages : root, "missing 'stages' (a list of stages or a text spec)");
    }
  } catch (const SpecError& e) {
    throw SpecError(e.message(), e.text(), e.span(), path);
  }
  parsed.source = path;
  parsed.name = Stem(path);
  parsed.min_disparity = schema.RangeKey(root, "min_disp");
  parsed.max_disparity = schema.RangeKey(root, "max_disp");
  if (parsed.min_disparity && parsed.max_disparity && *parsed.max_disparity <= *parsed.min_disparity) {
    schema.Fail(*root.Find("max_disp"), "max_disp (" + std::to_string(*parsed.max_disparity) +
                                             ") must be greater than min_disp (" +
                                             std::to_string(*parsed.min_disparity) + "); the range is [min_disp, max_disp)");
  }
  return parsed;
}

}  // namespace stereo
