// OptionsSchema: the single source of a stage's options — keys, types, defaults, help text.
//
// Every stage has one plain `FooOptions` struct with defaults in the struct, a comment per field,
// and `bool IsValid(std::string* error) const`. It also has a static Schema() that names each
// field once for the spec parser and for `stereo stages`:
//
//   struct BoxOptions {
//     int radius = 2;  // half window size in pixels, 0..30
//     bool IsValid(std::string* error) const;
//     static OptionsSchema<BoxOptions> Schema() {
//       return OptionsSchema<BoxOptions>()
//           .Int("r", &BoxOptions::radius, "half window size in pixels, 0..30");
//     }
//   };
//
// Defaults shown by `stereo stages` are read from a default-constructed struct, so they cannot
// drift from the code.
#pragma once

#include <functional>
#include <string>
#include <utility>
#include <vector>

namespace stereo {

enum class OptionType { kInt, kFloat, kBool, kString, kChoice };
const char* OptionTypeName(OptionType type);  // "int", "float", "bool", "string", "choice"

// What `stereo stages` prints for one option.
struct OptionInfo {
  std::string key;
  OptionType type = OptionType::kInt;
  std::string default_value;         // formatted as the parser accepts it
  std::string help;
  std::vector<std::string> choices;  // for kChoice
};

// Text -> value parsing shared by all schemas. Return false and set *error on bad text.
bool ParseIntOption(const std::string& text, int* value, std::string* error);
bool ParseFloatOption(const std::string& text, float* value, std::string* error);
bool ParseBoolOption(const std::string& text, bool* value, std::string* error);  // true/false/1/0/yes/no/on/off
std::string FormatFloatOption(float value);

template <typename Options>
class OptionsSchema {
 public:
  struct Entry {
    OptionInfo info;
    std::function<bool(Options*, const std::string&, std::string*)> set;
    std::function<std::string(const Options&)> get;
  };

  OptionsSchema& Int(const char* key, int Options::*field, const char* help) {
    return Add(key, OptionType::kInt, help, {},
               [field](Options* o, const std::string& t, std::string* e) { return ParseIntOption(t, &(o->*field), e); },
               [field](const Options& o) { return std::to_string(o.*field); });
  }
  OptionsSchema& Float(const char* key, float Options::*field, const char* help) {
    return Add(key, OptionType::kFloat, help, {},
               [field](Options* o, const std::string& t, std::string* e) { return ParseFloatOption(t, &(o->*field), e); },
               [field](const Options& o) { return FormatFloatOption(o.*field); });
  }
  OptionsSchema& Bool(const char* key, bool Options::*field, const char* help) {
    return Add(key, OptionType::kBool, help, {},
               [field](Options* o, const std::string& t, std::string* e) { return ParseBoolOption(t, &(o->*field), e); },
               [field](const Options& o) { return std::string(o.*field ? "true" : "false"); });
  }
  OptionsSchema& String(const char* key, std::string Options::*field, const char* help) {
    return Add(key, OptionType::kString, help, {},
               [field](Options* o, const std::string& t, std::string*) { o->*field = t; return true; },
               [field](const Options& o) { return o.*field; });
  }
  // An enum (or any type) chosen by name: `names` maps each accepted word to its value.
  template <typename E>
  OptionsSchema& Choice(const char* key, E Options::*field, std::vector<std::pair<std::string, E>> names,
                        const char* help) {
    std::vector<std::string> words;
    for (const auto& n : names) words.push_back(n.first);
    return Add(key, OptionType::kChoice, help, words,
               [field, names](Options* o, const std::string& t, std::string* e) {
                 for (const auto& n : names) {
                   if (n.first == t) { o->*field = n.second; return true; }
                 }
                 std::string list;
                 for (const auto& n : names) list += (list.empty() ? "" : ", ") + n.first;
                 *e = "expected one of {" + list + "}, got '" + t + "'";
                 return false;
               },
               [field, names](const Options& o) {
                 for (const auto& n : names) if (n.second == o.*field) return n.first;
                 return std::string("?");
               });
  }

  const std::vector<Entry>& entries() const { return entries_; }
  const Entry* Find(const std::string& key) const {
    for (const auto& e : entries_) if (e.info.key == key) return &e;
    return nullptr;
  }
  // Infos with defaults taken from a default-constructed Options.
  std::vector<OptionInfo> Describe() const {
    std::vector<OptionInfo> out;
    const Options defaults{};
    for (const auto& e : entries_) {
      OptionInfo info = e.info;
      info.default_value = e.get(defaults);
      out.push_back(std::move(info));
    }
    return out;
  }

 private:
  OptionsSchema& Add(const char* key, OptionType type, const char* help, std::vector<std::string> choices,
                     std::function<bool(Options*, const std::string&, std::string*)> set,
                     std::function<std::string(const Options&)> get) {
    Entry e;
    e.info.key = key;
    e.info.type = type;
    e.info.help = help;
    e.info.choices = std::move(choices);
    e.set = std::move(set);
    e.get = std::move(get);
    entries_.push_back(std::move(e));
    return *this;
  }
  std::vector<Entry> entries_;
};

}  // namespace stereo
