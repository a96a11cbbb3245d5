#include "stereo/nn/train/config.h"

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <functional>
#include <map>
#include <sstream>

#include "spec/mini_yaml.h"  // the strict YAML / JSON reader of stereo::core (private header)
#include "stereo/base/error.h"

namespace stereo::nn::train {
namespace {

using spec_file::Node;

// Reads typed values out of the parsed tree, failing with 'file':LINE:COL.
class ConfigReader {
 public:
  ConfigReader(const std::string& text, const std::string& path) : text_(text), path_(path) {}

  [[noreturn]] void Fail(const Node& at, const std::string& what) const {
    throw FormatError(spec_file::Where(text_, path_, at.offset) + ": " + what);
  }

  // Calls handle(key, value) for every entry of map `node`; keys not in `known` are errors.
  void ForEach(const Node& node, const std::string& what, const std::vector<std::string>& known,
               const std::function<void(const std::string&, const Node&)>& handle) const {
    if (node.kind != Node::Kind::kMap) Fail(node, what + " must be a map");
    for (size_t i = 0; i < node.keys.size(); ++i) {
      const std::string& key = node.keys[i].scalar;
      bool ok = false;
      for (const auto& k : known) ok = ok || k == key;
      if (!ok) {
        std::string list;
        for (const auto& k : known) list += (list.empty() ? "" : ", ") + k;
        Fail(node.keys[i], "unknown key '" + key + "' in " + what + " (keys: " + list + ")");
      }
      handle(key, node.items[i]);
    }
  }

  std::string String(const Node& n, const std::string& what) const {
    if (n.kind != Node::Kind::kScalar) Fail(n, what + " must be a string");
    return n.scalar;
  }
  double Number(const Node& n, const std::string& what, double lo, double hi) const {
    if (n.kind != Node::Kind::kScalar || n.quoted) Fail(n, what + " must be a number");
    errno = 0;
    char* end = nullptr;
    const double v = std::strtod(n.scalar.c_str(), &end);
    if (n.scalar.empty() || *end != '\0' || errno != 0 || !std::isfinite(v)) {
      Fail(n, what + " must be a number, got '" + n.scalar + "'");
    }
    if (v < lo || v > hi) {
      std::ostringstream s;
      s << what << " must be in [" << lo << ", " << hi << "], got " << n.scalar;
      Fail(n, s.str());
    }
    return v;
  }
  int64_t Integer(const Node& n, const std::string& what, int64_t lo, int64_t hi) const {
    const double v = Number(n, what, static_cast<double>(lo), static_cast<double>(hi));
    if (v != std::floor(v)) Fail(n, what + " must be an integer, got '" + n.scalar + "'");
    return static_cast<int64_t>(v);
  }
  bool Bool(const Node& n, const std::string& what) const {
    if (n.kind == Node::Kind::kScalar && !n.quoted) {
      std::string s = n.scalar;
      for (auto& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
      if (s == "true") return true;
      if (s == "false") return false;
    }
    Fail(n, what + " must be true or false");
  }
  const Node& Sequence(const Node& n, const std::string& what) const {
    if (n.kind != Node::Kind::kSequence) Fail(n, what + " must be a list");
    return n;
  }
  std::vector<std::string> Strings(const Node& n, const std::string& what) const {
    if (n.kind == Node::Kind::kScalar) return {n.scalar};
    std::vector<std::string> out;
    for (const Node& item : Sequence(n, what).items) out.push_back(String(item, what + " entry"));
    return out;
  }
  void Size(const Node& n, const std::string& what, int* width, int* height) const {
    if (n.kind != Node::Kind::kSequence || n.items.size() != 2) Fail(n, what + " must be [width, height]");
    *width = static_cast<int>(Integer(n.items[0], what + " width", 16, 8192));
    *height = static_cast<int>(Integer(n.items[1], what + " height", 16, 8192));
    if (*width % 16 != 0 || *height % 16 != 0) Fail(n, what + " must be multiples of 16 (the network's stride)");
  }

  void Sources(const Node& list, const std::string& what, std::vector<DataSourceConfig>* out) const {
    for (size_t i = 0; i < Sequence(list, what).items.size(); ++i) {
      const Node& item = list.items[i];
      const std::string name = what + "[" + std::to_string(i) + "]";
      if (item.kind != Node::Kind::kMap || item.keys.size() != 1) {
        Fail(item, name + " must be a one-key map: synthetic: {...} or scenes: {...}");
      }
      DataSourceConfig s;
      const std::string kind = item.keys[0].scalar;
      const Node& body = item.items[0];
      const Node empty_map = [] { Node m; m.kind = Node::Kind::kMap; return m; }();
      const Node& b = body.kind == Node::Kind::kNull ? empty_map : body;
      if (kind == "synthetic") {
        s.kind = DataSourceConfig::Kind::kSynthetic;
        ForEach(b, name + ".synthetic", {"count", "width", "height", "max_disparity", "objects", "noise", "seed"},
                [&](const std::string& k, const Node& v) {
                  const std::string w = name + ".synthetic." + k;
                  if (k == "count") s.count = static_cast<int>(Integer(v, w, 1, 100000));
                  if (k == "width") s.width = static_cast<int>(Integer(v, w, 16, 8192));
                  if (k == "height") s.height = static_cast<int>(Integer(v, w, 16, 8192));
                  if (k == "max_disparity") s.max_disparity = static_cast<float>(Number(v, w, 1.0, 1024.0));
                  if (k == "objects") s.num_objects = static_cast<int>(Integer(v, w, 0, 16));
                  if (k == "noise") s.noise = static_cast<float>(Number(v, w, 0.0, 100.0));
                  if (k == "seed") s.seed = static_cast<uint64_t>(Integer(v, w, 0, int64_t{1} << 52));
                });
      } else if (kind == "scenes") {
        s.kind = DataSourceConfig::Kind::kScenes;
        const Node* split_node = nullptr;
        ForEach(b, name + ".scenes", {"path", "include", "exclude", "split", "val_every", "split_file"},
                [&](const std::string& k, const Node& v) {
                  const std::string w = name + ".scenes." + k;
                  if (k == "path") s.path = String(v, w);
                  if (k == "include") s.include = Strings(v, w);
                  if (k == "exclude") s.exclude = Strings(v, w);
                  if (k == "val_every") s.val_every = static_cast<int>(Integer(v, w, 0, 1000000));
                  if (k == "split_file") s.split_file = String(v, w);
                  if (k == "split") split_node = &v;
                });
        if (split_node != nullptr) {
          s.split = String(*split_node, name + ".scenes.split");
          // With a split file the split is one of its labels (checked when the file is read).
          if (s.split_file.empty() && s.split != "all" && s.split != "train" && s.split != "val") {
            Fail(*split_node, name + ".scenes.split must be all, train or val, got '" + s.split + "'");
          }
        }
        if (s.path.empty()) Fail(item, name + ".scenes needs a path");
        if (!s.split_file.empty() && s.val_every > 0) Fail(item, name + ".scenes: split_file and val_every exclude each other");
        if (!s.split_file.empty() && s.split == "all") Fail(item, name + ".scenes: split_file needs a split (a label of the file)");
        if (s.split_file.empty() && s.split != "all" && s.val_every == 0) Fail(item, name + ".scenes: split " + s.split + " needs val_every > 0");
      } else {
        Fail(item.keys[0], name + ": unknown data source '" + kind + "' (sources: synthetic, scenes)");
      }
      out->push_back(s);
    }
  }

 private:
  const std::string& text_;
  const std::string& path_;
};

bool EndsWith(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

}  // namespace

bool TrainConfig::IsValid(std::string* error) const {
  std::string e;
  if (model.empty()) e = "model is required (a learned stage spec, e.g. lac_gwcnet(refine=dsr))";
  else if (train_data.empty()) e = "train_data needs at least one source";
  else if (iterations <= 0 && !(epochs > 0.0)) e = "iterations or epochs must be > 0";
  else if (iterations > 0 && epochs > 0.0) e = "give iterations or epochs, not both";
  else if (batch_size < 1 || batch_size > 64) e = "batch_size must be in 1..64";
  else if (accumulation < 1 || accumulation > 1024) e = "accumulation must be in 1..1024";
  else if (crop_width < 16 || crop_height < 16 || crop_width % 16 || crop_height % 16) e = "crop must be multiples of 16";
  else if (val_crop_width < 16 || val_crop_height < 16 || val_crop_width % 16 || val_crop_height % 16) e = "val_crop must be multiples of 16";
  else if (!(color_jitter >= 0 && color_jitter <= 1) || !(asymmetric_gain >= 0 && asymmetric_gain <= 1)) e = "augmentation factors must be in [0, 1]";
  else if (!(lr > 0)) e = "lr must be > 0";
  else if (!(beta1 >= 0 && beta1 < 1) || !(beta2 >= 0 && beta2 < 1)) e = "betas must be in [0, 1)";
  else if (!(eps > 0) || !(weight_decay >= 0)) e = "eps must be > 0 and weight_decay >= 0";
  else if (schedule != "constant" && schedule != "step" && schedule != "multistep") e = "schedule type must be constant, step or multistep";
  else if (schedule == "step" && step_size < 1) e = "schedule step_size must be >= 1";
  else if (!(gamma > 0)) e = "schedule gamma must be > 0";
  else if (head_weights.size() != 3) e = "loss head_weights needs three weights";
  else if (val_interval < 0 || checkpoint_interval < 0 || log_interval < 1) e = "intervals must be >= 0 (log_interval >= 1)";
  else if (val_interval > 0 && val_data.empty()) e = "val_interval > 0 needs val_data";
  else if (max_disp != 0 && (max_disp < 4 || max_disp % 4 != 0)) e = "max_disp must be a multiple of 4 >= 4";
  for (size_t i = 1; e.empty() && i < milestones.size(); ++i) {
    if (milestones[i] <= milestones[i - 1]) e = "schedule milestones must increase";
  }
  if (!e.empty() && error != nullptr) *error = e;
  return e.empty();
}

TrainConfig ParseTrainConfig(const std::string& text, const std::string& path) {
  if (text.size() > spec_file::kMaxFileBytes) throw FormatError("'" + path + "': a training config is at most 1 MiB");
  Node root;
  if (EndsWith(path, ".json")) root = spec_file::ParseJson(text, path);
  else if (EndsWith(path, ".yaml") || EndsWith(path, ".yml")) root = spec_file::ParseYaml(text, path);
  else throw InvalidArgument("'" + path + "': a training config must be .yaml, .yml or .json");
  ConfigReader r(text, path);
  TrainConfig c;
  c.source = path;
  c.val_crop_width = -1;
  r.ForEach(root, "the config",
            {"model", "max_disp", "seed", "iterations", "epochs", "batch_size", "accumulation", "crop",
             "augment", "optimizer", "schedule", "loss", "train_data", "val_data", "val_crop", "val_interval",
             "checkpoint_interval", "log_interval", "recompute"},
            [&](const std::string& k, const Node& v) {
              if (k == "recompute") c.recompute = r.Bool(v, k);
              if (k == "model") c.model = r.String(v, k);
              if (k == "max_disp") c.max_disp = static_cast<int>(r.Integer(v, k, 4, 1024));
              if (k == "seed") c.seed = static_cast<uint64_t>(r.Integer(v, k, 0, int64_t{1} << 52));
              if (k == "iterations") c.iterations = r.Integer(v, k, 1, int64_t{1} << 40);
              if (k == "epochs") c.epochs = r.Number(v, k, 1e-9, 1e9);
              if (k == "batch_size") c.batch_size = static_cast<int>(r.Integer(v, k, 1, 64));
              if (k == "accumulation") c.accumulation = static_cast<int>(r.Integer(v, k, 1, 1024));
              if (k == "crop") r.Size(v, k, &c.crop_width, &c.crop_height);
              if (k == "val_crop") r.Size(v, k, &c.val_crop_width, &c.val_crop_height);
              if (k == "val_interval") c.val_interval = r.Integer(v, k, 0, int64_t{1} << 40);
              if (k == "checkpoint_interval") c.checkpoint_interval = r.Integer(v, k, 0, int64_t{1} << 40);
              if (k == "log_interval") c.log_interval = r.Integer(v, k, 1, int64_t{1} << 40);
              if (k == "augment") {
                r.ForEach(v, k, {"color_jitter", "asymmetric_gain", "vertical_flip"}, [&](const std::string& a, const Node& x) {
                  if (a == "color_jitter") c.color_jitter = r.Number(x, k + "." + a, 0, 1);
                  if (a == "asymmetric_gain") c.asymmetric_gain = r.Number(x, k + "." + a, 0, 1);
                  if (a == "vertical_flip") c.vertical_flip = r.Bool(x, k + "." + a);
                });
              }
              if (k == "optimizer") {
                r.ForEach(v, k, {"type", "lr", "beta1", "beta2", "eps", "weight_decay"}, [&](const std::string& a, const Node& x) {
                  const std::string w = k + "." + a;
                  if (a == "type" && r.String(x, w) != "adam") r.Fail(x, w + ": only adam is supported");
                  if (a == "lr") c.lr = r.Number(x, w, 1e-12, 10);
                  if (a == "beta1") c.beta1 = r.Number(x, w, 0, 0.999999);
                  if (a == "beta2") c.beta2 = r.Number(x, w, 0, 0.999999999);
                  if (a == "eps") c.eps = r.Number(x, w, 1e-20, 1);
                  if (a == "weight_decay") c.weight_decay = r.Number(x, w, 0, 1);
                });
              }
              if (k == "schedule") {
                r.ForEach(v, k, {"type", "step_size", "milestones", "gamma"}, [&](const std::string& a, const Node& x) {
                  const std::string w = k + "." + a;
                  if (a == "type") {
                    c.schedule = r.String(x, w);
                    if (c.schedule != "constant" && c.schedule != "step" && c.schedule != "multistep") {
                      r.Fail(x, w + " must be constant, step or multistep, got '" + c.schedule + "'");
                    }
                  }
                  if (a == "step_size") c.step_size = static_cast<int>(r.Integer(x, w, 1, 1 << 30));
                  if (a == "gamma") c.gamma = r.Number(x, w, 1e-12, 1e6);
                  if (a == "milestones") {
                    for (const Node& m : r.Sequence(x, w).items) c.milestones.push_back(static_cast<int>(r.Integer(m, w, 1, 1 << 30)));
                  }
                });
              }
              if (k == "loss") {
                r.ForEach(v, k, {"head_weights", "refined_weight", "mu", "laplace_scale", "margin"}, [&](const std::string& a, const Node& x) {
                  const std::string w = k + "." + a;
                  if (a == "margin") c.margin = r.Number(x, w, 0, 2);
                  if (a == "refined_weight") c.refined_weight = r.Number(x, w, 0, 1e6);
                  if (a == "mu") c.mu = r.Number(x, w, 0, 1e6);
                  if (a == "laplace_scale") c.laplace_scale = r.Number(x, w, 1e-6, 1e6);
                  if (a == "head_weights") {
                    c.head_weights.clear();
                    for (const Node& m : r.Sequence(x, w).items) c.head_weights.push_back(r.Number(m, w, 0, 1e6));
                    if (c.head_weights.size() != 3) r.Fail(x, w + " needs three weights (one per hourglass)");
                  }
                });
              }
              if (k == "train_data") r.Sources(v, k, &c.train_data);
              if (k == "val_data") r.Sources(v, k, &c.val_data);
            });
  if (c.val_crop_width < 0) {
    c.val_crop_width = c.crop_width;
    c.val_crop_height = c.crop_height;
  }
  std::string error;
  if (!c.IsValid(&error)) r.Fail(root, error);
  return c;
}

TrainConfig LoadTrainConfig(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw IoError("cannot open training config '" + path + "'");
  std::ostringstream s;
  s << in.rdbuf();
  return ParseTrainConfig(s.str(), path);
}

}  // namespace stereo::nn::train
