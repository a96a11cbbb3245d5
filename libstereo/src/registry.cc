#include "stereo/core/registry.h"

#include <algorithm>

#include "did_you_mean.h"

namespace stereo {

StageRegistry& StageRegistry::Global() {
  static StageRegistry registry;
  return registry;
}

void StageRegistry::BeginModule(const std::string& name) {
  current_module_ = name;
  if (std::find(modules_.begin(), modules_.end(), name) == modules_.end()) modules_.push_back(name);
}

void StageRegistry::Add(StageInfo info) {
  if (stages_.count(info.name) != 0) {
    throw InvalidArgument("stage '" + info.name + "' is registered twice");
  }
  if (info.module.empty()) info.module = current_module_;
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
    std::vector<std::string> names;
    for (const auto& [candidate, unused] : stages_) names.push_back(candidate);
    const std::string best = internal::ClosestName(name, names);
    if (!best.empty()) message += " (did you mean '" + best + "'?)";
    message += "; `stereo stages` lists them all";
    throw InvalidArgument(message);
  }
  return info->create(options);
}

}  // namespace stereo
