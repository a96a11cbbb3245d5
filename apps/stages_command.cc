// stereo stages / stereo presets: listings generated from the registries.
#include <algorithm>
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
                   "Lists every registered stage: kind, help, and each option with its type, default, help and range.\n"
                   "Use the names and options in pipeline specs: name(key=value, ...) > name > ...");
  flags.Positional("NAME", &only, "show only this stage", false);
  if (!flags.Parse(argc, argv)) return 0;
  RegisterBuiltinStages();
  const StageRegistry& registry = StageRegistry::Global();
  if (!only.empty() && registry.Find(only) == nullptr) registry.Create(only, {});  // throws with did-you-mean
  auto type_text = [](const OptionInfo& o) {
    std::string type = OptionTypeName(o.type);
    if (o.type == OptionType::kChoice) {
      type.clear();
      for (const auto& c : o.choices) type += (type.empty() ? "" : "|") + c;
    }
    return type;
  };
  // Column widths from the longest entry of the listing, so long option names stay aligned.
  int key_width = 14, type_width = 22, default_width = 10;
  for (const StageInfo* info : registry.List()) {
    if (!only.empty() && info->name != only) continue;
    for (const OptionInfo& o : info->options) {
      key_width = std::max(key_width, static_cast<int>(o.key.size()));
      type_width = std::max(type_width, static_cast<int>(type_text(o).size()));
      default_width = std::max(default_width, static_cast<int>(o.default_value.size()));
    }
  }
  for (const StageInfo* info : registry.List()) {
    if (!only.empty() && info->name != only) continue;
    std::printf("%s  [%s]  %s\n", info->name.c_str(), StageKindName(info->kind), info->help.c_str());
    for (const OptionInfo& o : info->options) {
      // The allowed values come from the schema that also checks them (options.h).
      const std::string help = o.range.empty() ? o.help : o.help + "; must be " + o.range.Describe();
      std::printf("    %-*s %-*s default %-*s %s\n", key_width, o.key.c_str(), type_width, type_text(o).c_str(),
                  default_width, o.default_value.c_str(), help.c_str());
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
