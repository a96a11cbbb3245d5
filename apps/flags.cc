#include "flags.h"

#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <iostream>

#include "stereo/core/options.h"

namespace stereo::cli {

size_t ParseByteSize(const std::string& text, const std::string& flag) {
  char* end = nullptr;
  errno = 0;
  const double number = std::strtod(text.c_str(), &end);
  const std::string suffix = end == nullptr ? "" : std::string(end);
  double scale = 1.0;
  if (suffix == "k" || suffix == "K") scale = 1024.0;
  else if (suffix == "M" || suffix == "m") scale = 1024.0 * 1024.0;
  else if (suffix == "G" || suffix == "g") scale = 1024.0 * 1024.0 * 1024.0;
  else if (!suffix.empty()) scale = -1.0;
  if (text.empty() || end == text.c_str() || scale < 0 || errno == ERANGE || !std::isfinite(number) ||
      number < 0 || number * scale > 1.8e19) {
    throw UsageError(flag + ": expected a byte count such as 512, 64k, 1.5M or 2G, got '" + text + "'");
  }
  return static_cast<size_t>(number * scale);
}

FlagParser::FlagParser(std::string command, std::string usage, std::string description)
    : command_(std::move(command)), usage_(std::move(usage)), description_(std::move(description)) {
  Flag help;
  help.short_name = "-h";
  help.long_name = "--help";
  help.help = "print this help and exit";
  help.takes_value = false;
  help.set = [](const std::string&, const std::string&) {};
  flags_.push_back(help);
}

void FlagParser::AddFlag(Flag flag) { flags_.push_back(std::move(flag)); }

void FlagParser::String(const std::string& short_name, const std::string& long_name, std::string* value,
                        const std::string& metavar, const std::string& help) {
  AddFlag({short_name, long_name, metavar, help, value->empty() ? "" : *value, true,
           [value](const std::string&, const std::string& text) { *value = text; }});
}

void FlagParser::Int(const std::string& short_name, const std::string& long_name, int* value,
                     const std::string& help) {
  AddFlag({short_name, long_name, "N", help, std::to_string(*value), true,
           [value](const std::string& name, const std::string& text) {
             std::string error;
             if (!ParseIntOption(text, value, &error)) throw UsageError(name + ": " + error);
           }});
}

void FlagParser::OptionalInt(const std::string& short_name, const std::string& long_name,
                             std::optional<int>* value, const std::string& help) {
  AddFlag({short_name, long_name, "N", help, "", true,
           [value](const std::string& name, const std::string& text) {
             int parsed = 0;
             std::string error;
             if (!ParseIntOption(text, &parsed, &error)) throw UsageError(name + ": " + error);
             *value = parsed;
           }});
}

void FlagParser::Bytes(const std::string& long_name, size_t* value, const std::string& help) {
  AddFlag({"", long_name, "BYTES", help, std::to_string(*value), true,
           [value](const std::string& name, const std::string& text) { *value = ParseByteSize(text, name); }});
}

void FlagParser::Bool(const std::string& long_name, bool* value, const std::string& help) {
  AddFlag({"", long_name, "", help, "", false,
           [value](const std::string&, const std::string&) { *value = true; }});
}

void FlagParser::Positional(const std::string& name, std::string* value, const std::string& help, bool required) {
  positionals_.push_back({name, help, value, required});
}

const FlagParser::Flag* FlagParser::FindFlag(const std::string& name) const {
  for (const Flag& f : flags_) {
    if (name == f.long_name || (!f.short_name.empty() && name == f.short_name)) return &f;
  }
  return nullptr;
}

bool FlagParser::Given(const std::string& long_name) const { return given_.count(long_name) > 0; }

bool FlagParser::Parse(int argc, char** argv) {
  given_.clear();
  size_t next_positional = 0;
  bool only_positionals = false;
  for (int i = 1; i < argc; ++i) {
    std::string arg = argv[i];
    if (!only_positionals && arg == "--") { only_positionals = true; continue; }
    const bool is_flag = !only_positionals && arg.size() > 1 && arg[0] == '-' &&
                         !(std::isdigit(static_cast<unsigned char>(arg[1])) || arg[1] == '.');
    if (!is_flag) {
      if (next_positional >= positionals_.size()) {
        throw UsageError("stereo " + command_ + ": unexpected argument '" + arg + "' (usage: stereo " +
                         command_ + " " + usage_ + ")");
      }
      *positionals_[next_positional++].value = arg;
      continue;
    }
    std::string value;
    bool has_inline_value = false;
    const size_t equals = arg.find('=');
    if (arg.compare(0, 2, "--") == 0 && equals != std::string::npos) {
      value = arg.substr(equals + 1);
      arg = arg.substr(0, equals);
      has_inline_value = true;
    }
    const Flag* flag = FindFlag(arg);
    if (flag == nullptr) {
      throw UsageError("stereo " + command_ + ": unknown flag '" + arg + "'; see `stereo " + command_ + " --help`");
    }
    if (flag->long_name == "--help") {
      std::cout << Help();
      return false;
    }
    if (!flag->takes_value) {
      if (has_inline_value) throw UsageError("stereo " + command_ + ": " + arg + " takes no value");
      given_[flag->long_name] = "";
      flag->set(arg, "");
      continue;
    }
    if (!has_inline_value) {
      if (i + 1 >= argc) {
        throw UsageError("stereo " + command_ + ": " + arg + " needs a value (" + flag->metavar + ")");
      }
      // `stereo bench-nn --model --help`: a help request is never taken as a flag's value.
      const std::string next = argv[i + 1];
      if (next == "--help" || next == "-h") {
        std::cout << Help();
        return false;
      }
      value = argv[++i];
    }
    // A repeated flag would silently keep only its last value: refuse it (lists are one value).
    const auto earlier = given_.find(flag->long_name);
    if (earlier != given_.end()) {
      throw UsageError("stereo " + command_ + ": " + flag->long_name + " given twice ('" + earlier->second +
                       "', then '" + value + "'); give it once" +
                       (flag->metavar.find("[,") != std::string::npos
                            ? " with a comma-separated list, e.g. " + flag->long_name + " " + earlier->second + "," + value
                            : std::string()));
    }
    given_[flag->long_name] = value;
    flag->set(arg, value);
  }
  for (size_t p = next_positional; p < positionals_.size(); ++p) {
    if (positionals_[p].required) {
      throw UsageError("stereo " + command_ + ": missing " + positionals_[p].name + " (usage: stereo " + command_ +
                       " " + usage_ + ")");
    }
  }
  return true;
}

std::string FlagParser::Help() const {
  std::string out = "usage: stereo " + command_ + " " + usage_ + "\n\n" + description_ + "\n";
  if (!positionals_.empty()) {
    out += "\narguments:\n";
    for (const Arg& a : positionals_) out += "  " + a.name + std::string(a.name.size() < 24 ? 24 - a.name.size() : 1, ' ') + a.help + "\n";
  }
  out += "\nflags:\n";
  for (const Flag& f : flags_) {
    std::string names = f.short_name.empty() ? "    " + f.long_name : f.short_name + ", " + f.long_name;
    if (f.takes_value) names += " " + f.metavar;
    std::string line = "  " + names;
    line += line.size() < 26 ? std::string(26 - line.size(), ' ') : "\n" + std::string(26, ' ');
    line += f.help;
    if (!f.default_text.empty()) line += " (default: " + f.default_text + ")";
    out += line + "\n";
  }
  return out;
}

}  // namespace stereo::cli
