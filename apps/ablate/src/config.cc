// Reading an ablation config (see ablate.h).
#include <fstream>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "mini_yaml.h"
#include "stereo/ablate/ablate.h"
#include "stereo/base/error.h"
#include "stereo/core/registry.h"

namespace stereo::ablate {
namespace {

using spec_file::Node;

struct Reader {
  std::string path, text;
  [[noreturn]] void Fail(const Node& at, const std::string& what) const {
    throw FormatError(spec_file::Where(text, path, at.offset) + ": " + what);
  }
  std::vector<std::string> Scalars(const Node& node, const std::string& what) const {
    std::vector<std::string> out;
    if (node.kind == Node::Kind::kScalar) return {node.scalar};
    if (node.kind != Node::Kind::kSequence) Fail(node, what + " must be a value or a sequence of values");
    for (const Node& item : node.items) {
      if (item.kind != Node::Kind::kScalar) Fail(item, what + " entries must be plain values");
      out.push_back(item.scalar);
    }
    return out;
  }
  std::string Scalar(const Node& node, const std::string& what) const {
    if (node.kind != Node::Kind::kScalar) Fail(node, what + " must be a plain value");
    return node.scalar;
  }
};

std::string Folder(const std::string& path) {
  const size_t slash = path.rfind('/');
  return slash == std::string::npos ? "" : path.substr(0, slash + 1);
}

// Sets stage.option = value on the first stage of that name; InvalidArgument when it is absent.
void SetOption(PipelineSpec* spec, const std::string& key, const std::string& value) {
  const size_t dot = key.find('.');
  const std::string stage = key.substr(0, dot), option = key.substr(dot + 1);
  for (StageSpec& s : spec->stages) {
    if (s.name != stage) continue;
    for (auto& kv : s.options) {
      if (kv.first == option) {
        kv.second = value;
        return;
      }
    }
    s.options.emplace_back(option, value);
    return;
  }
  throw InvalidArgument("sweep key '" + key + "': the pipeline '" + spec->ToString() + "' has no stage '" + stage + "'");
}

int ParseInt(const Reader& r, const Node& node, const std::string& what) {
  int v = 0;
  std::string error;
  if (!ParseIntOption(r.Scalar(node, what), &v, &error)) r.Fail(node, what + ": " + error);
  return v;
}

}  // namespace

AblateConfig LoadAblateConfig(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw IoError("cannot read ablation config '" + path + "'");
  std::ostringstream buffer;
  buffer << in.rdbuf();
  Reader r{path, buffer.str()};
  if (r.text.size() > spec_file::kMaxFileBytes) throw FormatError("'" + path + "': larger than 1 MiB");
  const bool json = path.size() > 5 && path.substr(path.size() - 5) == ".json";
  const Node root = json ? spec_file::ParseJson(r.text, path) : spec_file::ParseYaml(r.text, path);
  if (root.kind != Node::Kind::kMap) r.Fail(root, "the config must be a map with 'variants' and 'datasets'");
  static const std::set<std::string> kKeys = {"name", "datasets", "variants", "perturbations", "min_disp", "max_disp"};
  for (const Node& key : root.keys) {
    if (kKeys.count(key.scalar) == 0) {
      r.Fail(key, "unknown key '" + key.scalar + "' (expected name, datasets, variants, perturbations, min_disp, max_disp)");
    }
  }
  AblateConfig config;
  config.path = path;
  std::string base = path;
  const size_t slash = base.rfind('/');
  base = slash == std::string::npos ? base : base.substr(slash + 1);
  config.name = root.Find("name") ? r.Scalar(*root.Find("name"), "name") : base.substr(0, base.find('.'));
  const Node* datasets = root.Find("datasets");
  if (datasets == nullptr) r.Fail(root, "missing 'datasets' (a sequence of data folders)");
  for (const std::string& d : r.Scalars(*datasets, "datasets")) {
    config.data_roots.push_back(!d.empty() && d[0] == '/' ? d : Folder(path) + d);
  }
  if (config.data_roots.empty()) r.Fail(*datasets, "'datasets' is empty");
  if (const Node* p = root.Find("perturbations")) {
    for (const std::string& text : r.Scalars(*p, "perturbations")) {
      try {
        config.perturbations.push_back(ParsePerturbation(text));
      } catch (const InvalidArgument& e) {
        r.Fail(*p, e.what());
      }
    }
  }
  if (config.perturbations.empty()) config.perturbations.push_back(ParsePerturbation("none"));
  if (const Node* n = root.Find("min_disp")) config.min_disparity = ParseInt(r, *n, "min_disp");
  if (const Node* n = root.Find("max_disp")) config.max_disparity = ParseInt(r, *n, "max_disp");
  if (config.min_disparity && config.max_disparity && *config.max_disparity <= *config.min_disparity) {
    r.Fail(root, "max_disp must be larger than min_disp");
  }
  const Node* variants = root.Find("variants");
  if (variants == nullptr || variants->kind != Node::Kind::kSequence || variants->items.empty()) {
    r.Fail(variants ? *variants : root, "'variants' must be a non-empty sequence");
  }
  std::set<std::string> labels;
  for (const Node& v : variants->items) {
    std::string label, spec_text;
    std::vector<std::pair<std::string, std::vector<std::string>>> sweep;
    if (v.kind == Node::Kind::kScalar) {
      spec_text = v.scalar;
    } else if (v.kind == Node::Kind::kMap) {
      for (const Node& key : v.keys) {
        if (key.scalar != "label" && key.scalar != "spec" && key.scalar != "sweep") {
          r.Fail(key, "unknown variant key '" + key.scalar + "' (expected label, spec, sweep)");
        }
      }
      if (v.Find("spec") == nullptr) r.Fail(v, "a variant map needs 'spec'");
      spec_text = r.Scalar(*v.Find("spec"), "spec");
      if (v.Find("label")) label = r.Scalar(*v.Find("label"), "label");
      if (const Node* s = v.Find("sweep")) {
        if (s->kind != Node::Kind::kMap) r.Fail(*s, "'sweep' must be a map stage.option: [values]");
        for (size_t i = 0; i < s->keys.size(); ++i) {
          const std::string& key = s->keys[i].scalar;
          if (key.find('.') == std::string::npos || key.front() == '.' || key.back() == '.') {
            r.Fail(s->keys[i], "sweep key '" + key + "' must be stage.option");
          }
          sweep.emplace_back(key, r.Scalars(s->items[i], "sweep values"));
          if (sweep.back().second.empty()) r.Fail(s->items[i], "sweep '" + key + "' has no values");
        }
      }
    } else {
      r.Fail(v, "a variant must be a spec (text or preset) or a map {label, spec, sweep}");
    }
    PipelineSpec base_spec;
    try {
      base_spec = ResolvePipelineSpec(spec_text);
    } catch (const Error& e) {
      r.Fail(v, std::string("variant: ") + e.what());
    }
    if (label.empty()) label = base_spec.name.empty() ? spec_text : base_spec.name;
    // Cartesian product of the sweep values, first key outermost.
    std::vector<size_t> index(sweep.size(), 0);
    while (true) {
      Variant out;
      out.spec = base_spec;
      out.label = label;
      try {
        for (size_t i = 0; i < sweep.size(); ++i) {
          SetOption(&out.spec, sweep[i].first, sweep[i].second[index[i]]);
          out.label += " " + sweep[i].first + "=" + sweep[i].second[index[i]];
        }
        // weights=FILE relative to the config's folder, like the data folders.
        bool rewritten = !sweep.empty();
        for (StageSpec& stage : out.spec.stages) {
          for (auto& kv : stage.options) {
            if (kv.first == "weights" && !kv.second.empty() && kv.second[0] != '/') {
              kv.second = Folder(path) + kv.second;
              rewritten = true;
            }
          }
        }
        if (rewritten) out.spec = ParsePipelineSpec(out.spec.ToString());
        BuildPipeline(out.spec, StageRegistry::Global());
      } catch (const Error& e) {
        r.Fail(v, "variant '" + out.label + "': " + e.what());
      }
      out.spec.name = out.label;
      if (!labels.insert(out.label).second) r.Fail(v, "variant label '" + out.label + "' is used twice");
      config.variants.push_back(std::move(out));
      size_t i = sweep.size();
      while (i > 0 && ++index[i - 1] == sweep[i - 1].second.size()) index[--i] = 0;
      if (i == 0) break;
    }
  }
  return config;
}

}  // namespace stereo::ablate
