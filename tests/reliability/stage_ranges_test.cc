// Every built-in stage option with a declared range (its schema, options.h): a value just outside
// is refused by the spec builder with one message naming the stage, the option, the range and the
// value, and the default lies inside. The ranges come from the same schema `stereo stages` prints.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "stereo/core/options.h"
#include "stereo/core/registry.h"
#include "stereo/core/spec.h"
#include "stereo/stages/builtin.h"

namespace stereo {
namespace {

// The values just outside `r` that a spec can state: past each bound, and an even one when the
// range asks for odd values.
std::vector<double> OutsideValues(const OptionRange& r) {
  std::vector<double> out;
  if (r.max) out.push_back(r.max_open ? *r.max : *r.max + 1);
  if (r.min) out.push_back(r.min_open ? *r.min : *r.min - 1);
  if (!r.allowed.empty()) out.push_back(*std::max_element(r.allowed.begin(), r.allowed.end()) + 1);
  if (r.odd) out.push_back(r.min ? std::ceil(*r.min / 2) * 2 + 2 : 2);
  return out;
}

std::string SpecValue(OptionType type, double v) {
  return type == OptionType::kInt ? std::to_string(static_cast<int>(v)) : FormatFloatOption(static_cast<float>(v));
}

// The SpecError that building `text` throws; fails the test when it builds.
SpecError BuildError(const std::string& text) {
  try {
    BuildPipeline(ParsePipelineSpec(text), StageRegistry::Global());
  } catch (const SpecError& e) {
    return e;
  }
  ADD_FAILURE() << text << " was accepted";
  return SpecError("", text, {});
}

TEST(StageRanges, EveryDeclaredRangeIsEnforcedWithOneMessage) {
  RegisterBuiltinStages();
  int ranged = 0, rejected = 0;
  for (const StageInfo* stage : StageRegistry::Global().List()) {
    for (const OptionInfo& option : stage->options) {
      if (option.range.empty()) continue;
      ++ranged;
      EXPECT_TRUE(option.type == OptionType::kInt || option.type == OptionType::kFloat) << option.key;
      const std::string range = option.range.Describe();
      for (double v : OutsideValues(option.range)) {
        ASSERT_FALSE(option.range.Contains(v)) << stage->name << "." << option.key << " = " << v;
        const std::string value = SpecValue(option.type, v);
        const SpecError e = BuildError(stage->name + "(" + option.key + "=" + value + ")");
        EXPECT_EQ(e.message(), "stage '" + stage->name + "': " + option.key + " must be " + range + ", got " + value);
        EXPECT_EQ(e.span().position, 0u);  // the caret sits under the stage name
        EXPECT_EQ(e.span().length, stage->name.size());
        rejected += e.message().empty() ? 0 : 1;
      }
    }
    // The defaults satisfy every range (and every cross-field rule).
    EXPECT_NO_THROW(StageRegistry::Global().Create(stage->name, {})) << stage->name;
  }
  EXPECT_GT(ranged, 50);
  EXPECT_GT(rejected, ranged);
  std::printf("%d ranged options, %d out-of-range values refused\n", ranged, rejected);
}

}  // namespace
}  // namespace stereo
