#include <algorithm>
#include <cctype>
#include <fstream>

#include "stereo/core/spec.h"

namespace stereo {
namespace {

bool HasSpecFileExtension(const std::string& argument) {
  const size_t dot = argument.find_last_of('.');
  if (dot == std::string::npos) return false;
  std::string ext = argument.substr(dot);
  for (char& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return ext == ".yaml" || ext == ".yml" || ext == ".json";
}

std::string Trim(const std::string& s) {
  const size_t b = s.find_first_not_of(" \t\r\n");
  const size_t e = s.find_last_not_of(" \t\r\n");
  return b == std::string::npos ? std::string() : s.substr(b, e - b + 1);
}

}  // namespace

PresetRegistry& PresetRegistry::Global() {
  static PresetRegistry registry;
  return registry;
}

void PresetRegistry::Add(const std::string& name, const std::string& spec, const std::string& description) {
  if (Find(name) != nullptr) throw InvalidArgument("preset '" + name + "' is registered twice");
  ParsePipelineSpec(spec);  // syntax check now rather than at first use
  presets_.push_back({name, spec, description});
}

const Preset* PresetRegistry::Find(const std::string& name) const {
  for (const Preset& p : presets_) if (p.name == name) return &p;
  return nullptr;
}

std::vector<Preset> PresetRegistry::List() const {
  std::vector<Preset> out = presets_;
  std::sort(out.begin(), out.end(), [](const Preset& a, const Preset& b) { return a.name < b.name; });
  return out;
}

PipelineSpec ResolvePipelineSpec(const std::string& argument, const PresetRegistry& presets) {
  const std::string trimmed = Trim(argument);
  if (const Preset* preset = presets.Find(trimmed)) {
    PipelineSpec spec = ParsePipelineSpec(preset->spec);
    spec.name = preset->name;
    return spec;
  }
  if (HasSpecFileExtension(trimmed) && trimmed.find('(') == std::string::npos) {
    return LoadPipelineSpecFile(trimmed);
  }
  return ParsePipelineSpec(argument);
}

}  // namespace stereo
