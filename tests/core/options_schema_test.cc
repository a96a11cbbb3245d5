// The options schema's ranges (checked once, named in errors, shown by `stereo stages`), the
// RegisteredStage helper (name and kind written once) and the pipeline's single validation walk.
#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <limits>
#include <string>

#include "stereo/core/options.h"
#include "stereo/core/pipeline.h"
#include "stereo/core/registry.h"
#include "stereo/core/stage.h"

namespace stereo {
namespace {

struct RangedOptions {
  int window = 5, paths = 8;
  float weight = 0.5f, scale = 1.0f, fraction = 0.25f;
  enum class Mode { kA, kB } mode = Mode::kA;
  int low = 1, high = 3;  // cross-field rule: low <= high
  static OptionsSchema<RangedOptions> Schema() {
    return OptionsSchema<RangedOptions>()
        .Int("w", &RangedOptions::window, "window side").Range(1, 9).Odd()
        .Float("weight", &RangedOptions::weight, "weight").Range(0, 1)
        .Float("scale", &RangedOptions::scale, "scale").Above(0)
        .Int("paths", &RangedOptions::paths, "paths").OneOf({4, 8, 16})
        .Float("fraction", &RangedOptions::fraction, "fraction").Min(0).Below(1)
        .Choice("mode", &RangedOptions::mode, {{"a", Mode::kA}, {"b", Mode::kB}}, "mode")
        .Int("low", &RangedOptions::low, "low end").Min(0)
        .Int("high", &RangedOptions::high, "high end, >= low").Max(100);
  }
  bool IsValid(std::string* error) const {
    if (!Schema().Check(*this, error)) return false;
    if (low > high) {
      *error = "high must be >= low (" + std::to_string(low) + "), got " + std::to_string(high);
      return false;
    }
    return true;
  }
};

// IsValid's message for the defaults changed by `change`.
std::string ErrorOf(const std::function<void(RangedOptions*)>& change) {
  RangedOptions o;
  change(&o);
  std::string error;
  EXPECT_FALSE(o.IsValid(&error));
  return error;
}

TEST(OptionRange, DescribesAndChecksEveryKindOfBound) {
  const auto infos = RangedOptions::Schema().Describe();
  ASSERT_EQ(infos.size(), 8u);
  EXPECT_EQ(infos[0].range.Describe(), "odd and in 1..9");
  EXPECT_EQ(infos[1].range.Describe(), "in 0..1");
  EXPECT_EQ(infos[2].range.Describe(), "> 0");
  EXPECT_EQ(infos[3].range.Describe(), "4, 8 or 16");
  EXPECT_EQ(infos[4].range.Describe(), "in [0, 1)");
  EXPECT_EQ(infos[5].range.Describe(), "");  // choices list their values instead
  EXPECT_EQ(infos[6].range.Describe(), ">= 0");
  EXPECT_EQ(infos[7].range.Describe(), "<= 100");

  OptionRange odd;
  odd.odd = true;
  EXPECT_TRUE(odd.Contains(-3));
  EXPECT_FALSE(odd.Contains(-4));
  EXPECT_FALSE(odd.Contains(2.5));
  OptionRange open;
  open.min = 0.0;
  open.min_open = true;
  EXPECT_FALSE(open.Contains(0.0));
  EXPECT_TRUE(open.Contains(1e-30));
  EXPECT_FALSE(open.Contains(std::nan("")));
  EXPECT_FALSE(open.Contains(std::numeric_limits<double>::infinity()));
  EXPECT_TRUE(OptionRange{}.Contains(std::nan("")));  // no range declared: anything parsed
}

TEST(OptionsSchema, RangeErrorsNameTheKeyTheRangeAndTheValue) {
  std::string error;
  EXPECT_TRUE(RangedOptions{}.IsValid(&error)) << error;
  EXPECT_EQ(ErrorOf([](RangedOptions* o) { o->window = 8; }), "w must be odd and in 1..9, got 8");
  EXPECT_EQ(ErrorOf([](RangedOptions* o) { o->window = 11; }), "w must be odd and in 1..9, got 11");
  EXPECT_EQ(ErrorOf([](RangedOptions* o) { o->weight = 1.5f; }), "weight must be in 0..1, got 1.5");
  EXPECT_EQ(ErrorOf([](RangedOptions* o) { o->scale = 0.0f; }), "scale must be > 0, got 0");
  EXPECT_NE(ErrorOf([](RangedOptions* o) { o->scale = std::nanf(""); }).find("scale must be > 0"), std::string::npos);
  EXPECT_EQ(ErrorOf([](RangedOptions* o) { o->paths = 6; }), "paths must be 4, 8 or 16, got 6");
  EXPECT_EQ(ErrorOf([](RangedOptions* o) { o->fraction = 1.0f; }), "fraction must be in [0, 1), got 1");
  EXPECT_EQ(ErrorOf([](RangedOptions* o) { o->mode = static_cast<RangedOptions::Mode>(7); }),
            "mode must be one of {a, b}");
  EXPECT_EQ(ErrorOf([](RangedOptions* o) { o->high = 101; }), "high must be <= 100, got 101");
  // Ranges hold, the cross-field rule in IsValid does not.
  EXPECT_EQ(ErrorOf([](RangedOptions* o) { o->low = 5; }), "high must be >= low (5), got 3");
}

TEST(OptionsSchema, ThrowIfInvalidPrefixesTheStageAndRegistryErrorsNameIt) {
  RangedOptions o;
  o.paths = 5;
  try {
    ThrowIfInvalid(o, "toy");
    ADD_FAILURE() << "accepted paths=5";
  } catch (const InvalidArgument& e) {
    EXPECT_EQ(std::string(e.what()), "toy: paths must be 4, 8 or 16, got 5");
  }
  EXPECT_NO_THROW(ThrowIfInvalid(RangedOptions{}, "toy"));
  try {
    StageRegistry::BuildOptions<RangedOptions>("toy", {{"w", "10"}});
    ADD_FAILURE() << "accepted w=10";
  } catch (const OptionError& e) {
    EXPECT_EQ(e.reason(), OptionError::Reason::kInvalid);
    EXPECT_EQ(std::string(e.what()), "stage 'toy': w must be odd and in 1..9, got 10");
  }
}

// Stages that state their name, kind and help once: "makes" reads the images, "once" refines the
// disparity; both write a disparity.
template <Field kReads>
class FlowStage : public RegisteredStage<FlowStage<kReads>, RangedOptions> {
 public:
  static constexpr bool kMakes = kReads == kFieldImages;
  static constexpr StageRegistration kRegistration{kMakes ? "makes" : "once",
                                                   kMakes ? StageKind::kOptimization : StageKind::kRefinement,
                                                   kMakes ? "writes a disparity" : "named once"};
  explicit FlowStage(const RangedOptions&) {}
  FieldSet inputs() const override { return kReads; }
  FieldSet outputs() const override { return kFieldDisparity; }
  void Run(const Context&, StereoFrame*) const override {}
};
using MakesDisparity = FlowStage<kFieldImages>;
using OnceStage = FlowStage<kFieldDisparity>;

TEST(RegisteredStage, NameKindAndHelpComeFromTheRegistration) {
  StageRegistry registry;
  registry.Register<OnceStage, MakesDisparity>();
  EXPECT_NE(registry.Find("makes"), nullptr);
  const StageInfo* info = registry.Find("once");
  ASSERT_NE(info, nullptr);
  EXPECT_EQ(info->kind, StageKind::kRefinement);
  EXPECT_EQ(info->help, "named once");
  EXPECT_EQ(info->options.size(), 8u);
  const auto stage = registry.Create("once", {{"paths", "16"}});
  EXPECT_EQ(stage->name(), "once");
  EXPECT_EQ(stage->kind(), StageKind::kRefinement);
  EXPECT_THROW(registry.Create("once", {{"paths", "3"}}), OptionError);
}

TEST(PipelineProblem, FoundOnceWhileStagesAreAdded) {
  Pipeline empty;
  ASSERT_TRUE(empty.FindProblem().has_value());
  EXPECT_EQ(empty.FindProblem()->message, "pipeline is empty");

  Pipeline p;
  p.Add(std::make_unique<MakesDisparity>(RangedOptions{}));
  EXPECT_FALSE(p.FindProblem().has_value());
  p.Add(std::make_unique<OnceStage>(RangedOptions{}));
  EXPECT_FALSE(p.FindProblem().has_value());
  EXPECT_NO_THROW(p.Validate());

  Pipeline wrong;
  wrong.Add(std::make_unique<OnceStage>(RangedOptions{}));  // needs a disparity nobody made yet
  wrong.Add(std::make_unique<MakesDisparity>(RangedOptions{}));
  wrong.Add(std::make_unique<OnceStage>(RangedOptions{}));
  ASSERT_TRUE(wrong.FindProblem().has_value());
  EXPECT_EQ(wrong.FindProblem()->stage, 0u);
  EXPECT_EQ(wrong.FindProblem()->message, "stage 1 'once' needs disparity, which no earlier stage produces");
  EXPECT_THROW(wrong.Validate(), InvalidArgument);
}

}  // namespace
}  // namespace stereo
