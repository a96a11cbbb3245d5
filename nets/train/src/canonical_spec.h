// The canonical text spec of a trainable's options, logged and stored in checkpoints: every
// schema option in schema order except `skipped` ones (the weights file: a checkpoint carries
// its own weights), values with commas quoted.
#pragma once

#include <set>
#include <string>

#include "stereo/core/options.h"

namespace stereo::nn::train {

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

}  // namespace stereo::nn::train
