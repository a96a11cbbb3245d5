// OptionsSchema: the single source of a stage's options — keys, types, defaults, ranges, help.
//
// Every stage has one plain `FooOptions` struct with defaults in the struct and a static Schema()
// that names each field once, with its help text and its allowed values, for the spec parser,
// for validation and for `stereo stages`:
//
//   struct BoxOptions {
//     int radius = 2;
//     static OptionsSchema<BoxOptions> Schema() {
//       return OptionsSchema<BoxOptions>()
//           .Int("r", &BoxOptions::radius, "half window size in pixels").Range(0, 30);
//     }
//     bool IsValid(std::string* error) const { return Schema().Check(*this, error); }
//   };
//
// IsValid checks the schema's ranges first and then only the rules that relate several fields
// (e.g. p2 >= p1). A range failure reads "<key> must be <range>, got <value>", e.g.
// "r must be in 0..30, got 31"; `stereo stages` prints the same range after the help text.
// Defaults shown by `stereo stages` are read from a default-constructed struct, so they cannot
// drift from the code. ThrowIfInvalid() is the one place that turns IsValid's answer into an
// InvalidArgument.
#pragma once

#include <cassert>
#include <functional>
#include <optional>
#include <set>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "stereo/base/error.h"

namespace stereo {

enum class OptionType { kInt, kFloat, kBool, kString, kChoice };
const char* OptionTypeName(OptionType type);  // "int", "float", "bool", "string", "choice"

// The values a numeric option accepts, declared once in its schema. Empty = any parsed value.
struct OptionRange {
  std::optional<double> min, max;  // bounds, inclusive unless *_open
  bool min_open = false, max_open = false;
  bool odd = false;
  std::vector<double> allowed;     // when not empty, the only accepted values
  bool empty() const { return !min && !max && !odd && allowed.empty(); }
  // NaN and infinities are outside every non-empty range.
  bool Contains(double value) const;
  // "in 1..9", ">= 0", "> 0", "in [-1, 1)", "odd and in 3..7", "4, 8 or 16"; "" if empty.
  std::string Describe() const;
};

// What `stereo stages` prints for one option.
struct OptionInfo {
  std::string key;
  OptionType type = OptionType::kInt;
  std::string default_value;         // formatted as the parser accepts it
  std::string help;
  std::vector<std::string> choices;  // for kChoice
  OptionRange range;                 // a numeric option's allowed values (empty: any)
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
    std::function<double(const Options&)> number;  // Int / Float entries only
    OptionRange range;
    std::function<bool(const Options&)> is_choice;  // Choice entries only: the value has a name
  };

  OptionsSchema& Int(const char* key, int Options::*field, const char* help) {
    return Add(key, OptionType::kInt, help, {},
               [field](Options* o, const std::string& t, std::string* e) { return ParseIntOption(t, &(o->*field), e); },
               [field](const Options& o) { return std::to_string(o.*field); },
               [field](const Options& o) { return static_cast<double>(o.*field); });
  }
  OptionsSchema& Float(const char* key, float Options::*field, const char* help) {
    return Add(key, OptionType::kFloat, help, {},
               [field](Options* o, const std::string& t, std::string* e) { return ParseFloatOption(t, &(o->*field), e); },
               [field](const Options& o) { return FormatFloatOption(o.*field); },
               [field](const Options& o) { return static_cast<double>(o.*field); });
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
    Add(key, OptionType::kChoice, help, words,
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
    entries_.back().is_choice = [field, names](const Options& o) {
      for (const auto& n : names) if (n.second == o.*field) return true;
      return false;
    };
    return *this;
  }

  // Constraints on the numeric option added last: value >= v, value > v, value <= v, value < v,
  // lo <= value <= hi, odd, one of the listed values. They may be combined.
  OptionsSchema& Min(double v) { return Bound(&OptionRange::min, &OptionRange::min_open, v, false); }
  OptionsSchema& Above(double v) { return Bound(&OptionRange::min, &OptionRange::min_open, v, true); }
  OptionsSchema& Max(double v) { return Bound(&OptionRange::max, &OptionRange::max_open, v, false); }
  OptionsSchema& Below(double v) { return Bound(&OptionRange::max, &OptionRange::max_open, v, true); }
  OptionsSchema& Range(double lo, double hi) { return Min(lo).Max(hi); }
  OptionsSchema& Odd() { LastNumeric().odd = true; return *this; }
  OptionsSchema& OneOf(std::vector<double> values) { LastNumeric().allowed = std::move(values); return *this; }

  // True when every numeric option lies in its declared range and every choice holds one of its
  // values; else sets *error to "<key> must be <range>, got <value>" for the first that does not.
  bool Check(const Options& options, std::string* error) const {
    for (const auto& e : entries_) {
      if (e.is_choice && !e.is_choice(options)) {
        std::string list;
        for (const auto& c : e.info.choices) list += (list.empty() ? "" : ", ") + c;
        if (error != nullptr) *error = e.info.key + " must be one of {" + list + "}";
        return false;
      }
      if (e.range.empty() || e.range.Contains(e.number(options))) continue;
      if (error != nullptr) *error = e.info.key + " must be " + e.range.Describe() + ", got " + e.get(options);
      return false;
    }
    return true;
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
      info.range = e.range;
      out.push_back(std::move(info));
    }
    return out;
  }

 private:
  OptionsSchema& Add(const char* key, OptionType type, const char* help, std::vector<std::string> choices,
                     std::function<bool(Options*, const std::string&, std::string*)> set,
                     std::function<std::string(const Options&)> get,
                     std::function<double(const Options&)> number = nullptr) {
    Entry e;
    e.info.key = key;
    e.info.type = type;
    e.info.help = help;
    e.info.choices = std::move(choices);
    e.set = std::move(set);
    e.get = std::move(get);
    e.number = std::move(number);
    entries_.push_back(std::move(e));
    return *this;
  }
  OptionRange& LastNumeric() {
    assert(!entries_.empty() && entries_.back().number && "a range needs an Int or Float option before it");
    return entries_.back().range;
  }
  OptionsSchema& Bound(std::optional<double> OptionRange::*bound, bool OptionRange::*open, double v, bool is_open) {
    OptionRange& r = LastNumeric();
    r.*bound = v;
    r.*open = is_open;
    return *this;
  }
  std::vector<Entry> entries_;
};

// Throws InvalidArgument("<what>: <IsValid's message>") unless options.IsValid(): the check every
// stage function runs on the options it is handed. `what` names the stage or function.
template <typename Options>
void ThrowIfInvalid(const Options& options, std::string_view what) {
  std::string error;
  if (!options.IsValid(&error)) throw InvalidArgument(std::string(what) + ": " + error);
}

// The canonical text spec of a stage's options, "stage(key=value,...)": every schema option in
// schema order except `skipped` ones, values with commas quoted. What a trainable logs and
// stores in its checkpoints (without the weights file: a checkpoint carries its own weights).
template <typename Options>
std::string CanonicalSpec(const std::string& stage, const Options& options, const std::set<std::string>& skipped) {
  const auto schema = Options::Schema();  // entries() refers into it
  std::string spec = stage + "(";
  bool first = true;
  for (const auto& entry : schema.entries()) {
    if (skipped.count(entry.info.key)) continue;
    std::string value = entry.get(options);
    if (value.find(',') != std::string::npos) value = "\"" + value + "\"";
    spec += (first ? "" : ",") + entry.info.key + "=" + value;
    first = false;
  }
  return spec + ")";
}

}  // namespace stereo
