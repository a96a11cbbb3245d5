#include <gtest/gtest.h>

#include "stereo/core/spec.h"
#include "test_stages.h"

namespace stereo {
namespace {

using spec_test::MakeRegistry;

SpecError ExpectBuildError(const std::string& text) {
  const StageRegistry registry = MakeRegistry();
  try {
    BuildPipeline(ParsePipelineSpec(text), registry);
  } catch (const SpecError& e) {
    return e;
  }
  ADD_FAILURE() << "no SpecError for '" << text << "'";
  return SpecError("none", text, {});
}

TEST(BuildPipeline, CreatesStagesWithTheirOptions) {
  const StageRegistry registry = MakeRegistry();
  Pipeline p = BuildPipeline(ParsePipelineSpec("census(w=5, scale=2.5, flag=yes, label='a b') > wta"), registry);
  ASSERT_EQ(p.size(), 2u);
  const auto& cost = static_cast<const spec_test::CostStage&>(p.stage(0));
  EXPECT_EQ(cost.options_.w, 5);
  EXPECT_EQ(cost.options_.h, 7);  // default kept
  EXPECT_FLOAT_EQ(cost.options_.scale, 2.5f);
  EXPECT_TRUE(cost.options_.flag);
  EXPECT_EQ(cost.options_.label, "a b");
}

TEST(BuildPipeline, UnknownStageSuggestsACloseName) {
  const SpecError e = ExpectBuildError("census(w=9) > wat");
  EXPECT_EQ(e.span().position, 14u);
  EXPECT_EQ(e.span().length, 3u);
  EXPECT_NE(e.message().find("unknown stage 'wat' (did you mean 'wta'?)"), std::string::npos) << e.message();
  const SpecError far = ExpectBuildError("census > zzzzzz > wta");
  EXPECT_EQ(far.message().find("did you mean"), std::string::npos);
}

TEST(BuildPipeline, UnknownOptionPointsAtTheKeyAndListsOptions) {
  const SpecError e = ExpectBuildError("census(w=9,hh=7) > wta");
  EXPECT_EQ(e.span().position, 11u);
  EXPECT_EQ(e.span().length, 2u);
  EXPECT_EQ(e.message(),
            "unknown option 'hh' for stage 'census' (did you mean 'h'?) (options: w, h, scale, flag, label)");
  EXPECT_EQ(std::string(e.what()),
            e.message() + "\n  census(w=9,hh=7) > wta\n             ^^");
}

TEST(BuildPipeline, BadValuePointsAtTheValue) {
  const SpecError e = ExpectBuildError("census(w=9, h=seven) > wta");
  EXPECT_EQ(e.span().position, 14u);
  EXPECT_EQ(e.span().length, 5u);
  EXPECT_NE(e.message().find("expected an integer, got 'seven'"), std::string::npos) << e.message();
  const SpecError b = ExpectBuildError("census(flag=maybe) > wta");
  EXPECT_EQ(b.span().position, 12u);
}

TEST(BuildPipeline, IsValidFailurePointsAtTheStage) {
  const SpecError e = ExpectBuildError("wta > census(w=8)");
  // The IsValid failure of census comes before the order check.
  EXPECT_EQ(e.span().position, 6u);
  EXPECT_EQ(e.span().length, 6u);
  EXPECT_NE(e.message().find("w must be odd in 1..31, got 8"), std::string::npos) << e.message();
}

TEST(BuildPipeline, ImpossibleOrderPointsAtTheStageMissingItsInput) {
  const SpecError e = ExpectBuildError("census > wta > lr_check");
  EXPECT_EQ(e.span().position, 15u);
  EXPECT_EQ(e.span().length, 8u);
  EXPECT_NE(e.message().find("stage 3 'lr_check' needs disparity_right"), std::string::npos) << e.message();
  const SpecError first = ExpectBuildError("wta > census");
  EXPECT_EQ(first.span().position, 0u);
  // A pipeline without a disparity output: the caret goes under the last stage.
  const SpecError none = ExpectBuildError("census > census");
  EXPECT_EQ(none.span().position, 9u);
  EXPECT_NE(none.message().find("produces no disparity"), std::string::npos);
}

TEST(Presets, ExpandByExactNameOnly) {
  PresetRegistry presets;
  presets.Add("fast", "census(w=3,h=3) > wta", "small windows");
  EXPECT_THROW(presets.Add("fast", "wta", "again"), InvalidArgument);
  EXPECT_THROW(presets.Add("broken", "census >", "bad"), SpecError);
  const PipelineSpec spec = ResolvePipelineSpec(" fast ", presets);
  EXPECT_EQ(spec.name, "fast");
  ASSERT_EQ(spec.stages.size(), 2u);
  EXPECT_EQ(spec.stages[0].options[0].second, "3");
  // Not a preset: parsed as a text spec (here a single stage called "fast2").
  const PipelineSpec other = ResolvePipelineSpec("fast2", presets);
  EXPECT_EQ(other.stages[0].name, "fast2");
  ASSERT_EQ(presets.List().size(), 1u);
  EXPECT_EQ(presets.List()[0].description, "small windows");
  const StageRegistry registry = MakeRegistry();
  EXPECT_EQ(BuildPipeline(spec, registry).size(), 2u);
}

}  // namespace
}  // namespace stereo
