// A tiny command-line flag parser shared by every `stereo` subcommand.
//
// Each subcommand declares its flags with a default (the variable's current value), a help line,
// and its positional arguments; Parse() rejects unknown flags, missing values and bad numbers with
// a UsageError naming the flag, and prints the generated --help text (every flag with its
// default).
//
//   std::string spec = "sgm";
//   int threads = -1;
//   FlagParser flags("match", "LEFT RIGHT", "Computes the left disparity of a rectified pair.");
//   flags.String("-p", "--pipeline", &spec, "SPEC", "pipeline spec, preset or .yaml/.json file");
//   flags.Int("", "--threads", &threads, "worker threads, -1 = all cores");
//   flags.Positional("LEFT", &left, "left image");
//   if (!flags.Parse(argc, argv)) return 0;   // --help was printed
#pragma once

#include <cstddef>
#include <functional>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "stereo/base/error.h"

namespace stereo::cli {

// A mistake on the command line; main() maps it to exit code 2.
class UsageError : public InvalidArgument {
 public:
  using InvalidArgument::InvalidArgument;
};

// "512", "64k", "1.5M", "2G" (powers of 1024) -> bytes. Throws UsageError naming `flag`.
size_t ParseByteSize(const std::string& text, const std::string& flag);

class FlagParser {
 public:
  FlagParser(std::string command, std::string usage, std::string description);

  // `short_name` may be empty; `metavar` names the value in --help ("N", "FILE").
  void String(const std::string& short_name, const std::string& long_name, std::string* value,
              const std::string& metavar, const std::string& help);
  void Int(const std::string& short_name, const std::string& long_name, int* value,
           const std::string& help);
  // An int without a default: stays empty unless given.
  void OptionalInt(const std::string& short_name, const std::string& long_name, std::optional<int>* value,
                   const std::string& help);
  void Bytes(const std::string& long_name, size_t* value, const std::string& help);
  // A switch without a value.
  void Bool(const std::string& long_name, bool* value, const std::string& help);
  // Positional arguments in order; `required` ones must be given.
  void Positional(const std::string& name, std::string* value, const std::string& help, bool required = true);

  // argv[0] is the subcommand name. Returns false after printing --help to stdout.
  // A flag that takes a value may be given once: a repeat is a UsageError naming both values.
  bool Parse(int argc, char** argv);
  // Whether the flag (by long name, e.g. "--pipeline") was on the command line, even with an
  // empty value.
  bool Given(const std::string& long_name) const;
  std::string Help() const;

 private:
  struct Flag {
    std::string short_name, long_name, metavar, help, default_text;
    bool takes_value = true;
    std::function<void(const std::string& name, const std::string& value)> set;
  };
  struct Arg {
    std::string name, help;
    std::string* value;
    bool required;
  };
  void AddFlag(Flag flag);
  const Flag* FindFlag(const std::string& name) const;

  std::string command_, usage_, description_;
  std::vector<Flag> flags_;
  std::vector<Arg> positionals_;
  std::map<std::string, std::string> given_;  // long name -> value as given
};

}  // namespace stereo::cli
