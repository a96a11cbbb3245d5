#include "stereo/core/registry.h"

#include <algorithm>

namespace stereo {
namespace {

// Levenshtein distance, for "did you mean" suggestions.
size_t EditDistance(const std::string& a, const std::string& b) {
  std::vector<size_t> prev(b.size() + 1), cur(b.size() + 1);
  for (size_t j = 0; j <= b.size(); ++j) prev[j] = j;
  for (size_t i = 1; i <= a.size(); ++i) {
    cur[0] = i;
    for (size_t j = 1; j <= b.size(); ++j) {
      cur[j] = std::min({prev[j] + 1, cur[j - 1] + 1, prev[j - 1] + (a[i - 1] == b[j - 1] ? 0 : 1)});
    }
    std::swap(prev, cur);
  }
  return prev[b.size()];
}

}  // namespace

StageRegistry& StageRegistry::Global() {
  static StageRegistry registry;
  return registry;
}

void StageRegistry::Add(StageInfo info) {
  if (stages_.count(info.name) != 0) {
    throw InvalidArgument("stage '" + info.name + "' is registered twice");
  }
  const std::string name = info.name;
  stages_.emplace(name, std::move(info));
}

const StageInfo* StageRegistry::Find(const std::string& name) const {
  const auto it = stages_.find(name);
  return it == stages_.end() ? nullptr : &it->second;
}

std::vector<const StageInfo*> StageRegistry::List() const {
  std::vector<const StageInfo*> out;
  for (const auto& [name, info] : stages_) out.push_back(&info);
  std::stable_sort(out.begin(), out.end(), [](const StageInfo* a, const StageInfo* b) {
    return static_cast<int>(a->kind) < static_cast<int>(b->kind);
  });
  return out;
}

std::unique_ptr<Stage> StageRegistry::Create(const std::string& name,
                                             const OptionList& options) const {
  const StageInfo* info = Find(name);
  if (info == nullptr) {
    std::string message = "unknown stage '" + name + "'";
    std::string best;
    size_t best_distance = 3;  // suggest only close names
    for (const auto& [candidate, unused] : stages_) {
      const size_t d = EditDistance(name, candidate);
      if (d < best_distance) { best_distance = d; best = candidate; }
    }
    if (!best.empty()) message += " (did you mean '" + best + "'?)";
    message += "; `stereo stages` lists them all";
    throw InvalidArgument(message);
  }
  return info->create(options);
}

}  // namespace stereo
