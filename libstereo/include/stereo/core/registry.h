// StageRegistry: every stage by name, buildable from key=value options.
//
// Modules register their stages in an explicit function (static self-registration is dropped
// by linkers from static libraries):
//
//   void RegisterCensusStages(StageRegistry* registry) {
//     registry->BeginModule("census");  // the stages below belong to module "census"
//     registry->Register<CensusCostStage, CsCensusCostStage>();
//   }
//
// where CensusCostStage derives from RegisteredStage<CensusCostStage, CensusOptions> (its name,
// kind and help in kRegistration, stage.h), has a constructor
// `explicit CensusCostStage(const CensusOptions&)`, and CensusOptions has IsValid() and Schema()
// (see options.h). A stage that implements name() and
// kind() itself registers with Register<StageT, OptionsT>(name, kind, help). RegisterBuiltinStages() (in the
// stereo::stages target) registers every stage shipped with the toolkit.
#pragma once

#include <functional>
#include <map>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "stereo/base/error.h"
#include "stereo/core/options.h"
#include "stereo/core/stage.h"

namespace stereo {

// A bad stage option, with the key at fault so the spec parser can point at the token.
class OptionError : public InvalidArgument {
 public:
  enum class Reason {
    kUnknownKey,  // the stage has no option of that name
    kBadValue,    // the text does not parse as the option's type / choice
    kInvalid,     // parsed, but IsValid() rejected the combination
  };
  OptionError(Reason reason, std::string stage, std::string key, const std::string& message)
      : InvalidArgument(message), reason_(reason), stage_(std::move(stage)), key_(std::move(key)) {}
  Reason reason() const { return reason_; }
  const std::string& stage() const { return stage_; }
  const std::string& key() const { return key_; }  // empty for kInvalid

 private:
  Reason reason_;
  std::string stage_, key_;
};

using OptionList = std::vector<std::pair<std::string, std::string>>;  // ordered key=value pairs

struct StageInfo {
  std::string name;
  StageKind kind = StageKind::kCost;
  std::string help;
  std::vector<OptionInfo> options;  // with defaults
  std::string module;               // the module that registered it (BeginModule); may be empty
  // Builds the stage; throws OptionError.
  std::function<std::unique_ptr<Stage>(const OptionList&)> create;
};

class StageRegistry {
 public:
  // The process-wide registry used by the CLI and by Pipeline::FromSpec.
  static StageRegistry& Global();

  // RegisteredStages (stage.h): name, kind and help from each one's kRegistration, options from
  // its Options type.
  template <typename... StageTs>
  void Register() {
    (Register<StageTs, typename StageTs::Options>(StageTs::kRegistration.name, StageTs::kRegistration.kind,
                                                  StageTs::kRegistration.help),
     ...);
  }

  template <typename StageT, typename OptionsT>
  void Register(const std::string& name, StageKind kind, const std::string& help) {
    StageInfo info;
    info.name = name;
    info.kind = kind;
    info.help = help;
    info.options = OptionsT::Schema().Describe();
    info.create = [name](const OptionList& list) -> std::unique_ptr<Stage> {
      return std::make_unique<StageT>(BuildOptions<OptionsT>(name, list));
    };
    Add(std::move(info));
  }

  // Parses `list` into an OptionsT (defaults for keys not given) and validates it.
  template <typename OptionsT>
  static OptionsT BuildOptions(const std::string& stage, const OptionList& list) {
    const auto schema = OptionsT::Schema();
    OptionsT options{};
    for (const auto& [key, value] : list) {
      const auto* entry = schema.Find(key);
      if (entry == nullptr) {
        std::string keys;
        for (const auto& e : schema.entries()) keys += (keys.empty() ? "" : ", ") + e.info.key;
        throw OptionError(OptionError::Reason::kUnknownKey, stage, key,
                          "stage '" + stage + "' has no option '" + key + "' (options: " +
                              (keys.empty() ? "none" : keys) + ")");
      }
      std::string error;
      if (!entry->set(&options, value, &error)) {
        throw OptionError(OptionError::Reason::kBadValue, stage, key,
                          "stage '" + stage + "': option '" + key + "': " + error);
      }
    }
    std::string error;
    if (!options.IsValid(&error)) {
      throw OptionError(OptionError::Reason::kInvalid, stage, "", "stage '" + stage + "': " + error);
    }
    return options;
  }

  // Stages added from now on belong to module `name` (their StageInfo::module), and the module is
  // listed by Modules() even if it adds none. Each module's Register...Stages function calls it
  // first, so the list of modules in a build is whatever registered itself.
  void BeginModule(const std::string& name);
  // Modules in the order they began registering (each once).
  const std::vector<std::string>& Modules() const { return modules_; }

  // Adds a stage (to the current module, unless info.module is set); throws InvalidArgument if
  // the name is taken.
  void Add(StageInfo info);
  const StageInfo* Find(const std::string& name) const;  // nullptr if unknown
  std::vector<const StageInfo*> List() const;           // sorted by kind, then name
  // Throws InvalidArgument for an unknown name (listing close matches), OptionError otherwise.
  std::unique_ptr<Stage> Create(const std::string& name, const OptionList& options) const;

 private:
  std::map<std::string, StageInfo> stages_;
  std::vector<std::string> modules_;
  std::string current_module_;
};

}  // namespace stereo
