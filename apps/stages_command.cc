// stereo stages / stereo presets: listings generated from the registries.
#include <cstdio>

#include "commands.h"
#include "flags.h"
#include "stereo/core/registry.h"
#include "stereo/core/spec.h"
#include "stereo/stages/builtin.h"

namespace stereo::cli {

int RunStages(int argc, char** argv) {
  std::string only;
  FlagParser flags("stages", "[NAME] [flags]",
                   "Lists every registered stage: kind, help, and each option with its type, default and help.\n"
                   "Use the names and options in pipeline specs: name(key=value, ...) > name > ...");
  flags.Positional("NAME", &only, "show only this stage", false);
  if (!flags.Parse(argc, argv)) return 0;
  RegisterBuiltinStages();
  const StageRegistry& registry = StageRegistry::Global();
  if (!only.empty() && registry.Find(only) == nullptr) registry.Create(only, {});  // throws with did-you-mean
  for (const StageInfo* info : registry.List()) {
    if (!only.empty() && info->name != only) continue;
    std::printf("%s  [%s]  %s\n", info->name.c_str(), StageKindName(info->kind), info->help.c_str());
    for (const OptionInfo& o : info->options) {
      std::string type = OptionTypeName(o.type);
      if (o.type == OptionType::kChoice) {
        type.clear();
        for (const auto& c : o.choices) type += (type.empty() ? "" : "|") + c;
      }
      std::printf("    %-14s %-22s default %-10s %s\n", o.key.c_str(), type.c_str(), o.default_value.c_str(),
                  o.help.c_str());
    }
  }
  return 0;
}

int RunPresets(int argc, char** argv) {
  FlagParser flags("presets", "[flags]",
                   "Lists the named pipelines that -p accepts, with their spec and a description. Presets whose\n"
                   "stages this build lacks are listed as unavailable.");
  if (!flags.Parse(argc, argv)) return 0;
  RegisterBuiltinStages();
  for (const Preset& p : PresetRegistry::Global().List()) {
    std::printf("%-10s %s\n           %s\n", p.name.c_str(), p.description.c_str(), p.spec.c_str());
  }
  for (const UnavailablePreset& p : UnavailablePresets()) {
    std::string reason = p.reason.substr(0, p.reason.find('\n'));
    std::printf("%-10s (unavailable in this build: %s)\n           %s\n", p.name.c_str(), reason.c_str(),
                p.spec.c_str());
  }
  return 0;
}

}  // namespace stereo::cli
