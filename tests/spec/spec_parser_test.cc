#include <gtest/gtest.h>

#include "stereo/core/spec.h"

namespace stereo {
namespace {

// Parses `text`, expecting a SpecError whose caret covers [position, position + length).
SpecError ExpectSpecError(const std::string& text) {
  try {
    ParsePipelineSpec(text);
  } catch (const SpecError& e) {
    return e;
  }
  ADD_FAILURE() << "no SpecError for '" << text << "'";
  return SpecError("none", text, {});
}

TEST(SpecParser, ParsesStagesOptionsAndSpans) {
  const std::string text = "census(w=9,h=7) > sgm(paths=8) > wta(subpixel=parabola) > lr_check > fill > median(k=3)";
  const PipelineSpec spec = ParsePipelineSpec(text);
  ASSERT_EQ(spec.stages.size(), 6u);
  EXPECT_EQ(spec.stages[0].name, "census");
  ASSERT_EQ(spec.stages[0].options.size(), 2u);
  EXPECT_EQ(spec.stages[0].options[0], (std::pair<std::string, std::string>("w", "9")));
  EXPECT_EQ(spec.stages[0].options[1], (std::pair<std::string, std::string>("h", "7")));
  EXPECT_EQ(spec.stages[1].name_span.position, 18u);
  EXPECT_EQ(spec.stages[1].name_span.length, 3u);
  EXPECT_EQ(spec.stages[1].key_spans[0].position, 22u);
  EXPECT_EQ(spec.stages[1].value_spans[0].position, 28u);
  EXPECT_EQ(spec.stages[0].span.position, 0u);
  EXPECT_EQ(spec.stages[0].span.length, 15u);
  EXPECT_EQ(spec.stages[3].name, "lr_check");
  EXPECT_TRUE(spec.stages[3].options.empty());
  EXPECT_EQ(spec.stages[5].options[0].second, "3");
  EXPECT_EQ(spec.ToString(), text);
  EXPECT_FALSE(spec.min_disparity.has_value());
}

TEST(SpecParser, IgnoresWhitespaceAndAcceptsQuotedAndNegativeValues) {
  const PipelineSpec spec =
      ParsePipelineSpec("  census ( w = -3 ,label=\"a b,c)\" , s='it\\'s' )\n>\twta()  ");
  ASSERT_EQ(spec.stages.size(), 2u);
  ASSERT_EQ(spec.stages[0].options.size(), 3u);
  EXPECT_EQ(spec.stages[0].options[0].second, "-3");
  EXPECT_EQ(spec.stages[0].options[1].second, "a b,c)");
  EXPECT_EQ(spec.stages[0].options[2].second, "it's");
  EXPECT_TRUE(spec.stages[1].options.empty());
  EXPECT_EQ(spec.ToString(), "census(w=-3,label=\"a b,c)\",s=\"it's\") > wta");
  // The canonical form parses back to the same stages.
  const PipelineSpec again = ParsePipelineSpec(spec.ToString());
  EXPECT_EQ(again.stages[0].options, spec.stages[0].options);
  EXPECT_EQ(ParsePipelineSpec("a(x=1.5e-3)").stages[0].options[0].second, "1.5e-3");
}

TEST(SpecParser, SyntaxErrorsPointAtTheToken) {
  struct Case {
    std::string text;
    size_t position, length;
    std::string message_part;
  };
  const Case cases[] = {
      {"", 0, 0, "empty"},
      {"census > > wta", 9, 1, "empty stage"},
      {"> wta", 0, 1, "empty stage"},
      {"census > wta >", 13, 1, "trailing '>'"},
      {"census(w=9 > wta", 6, 1, "unclosed '('"},
      {"census(w=9", 6, 1, "unclosed '('"},
      {"census) > wta", 6, 1, "unbalanced ')'"},
      {"census(w=9)) > wta", 11, 1, "unbalanced ')'"},
      {"census(w 9)", 9, 1, "expected '='"},
      {"census(w=)", 9, 1, "has no value"},
      {"census(w=1,w=2)", 11, 1, "given twice"},
      {"census(w=1,)", 11, 1, "expected an option name"},
      {"census sgm", 7, 3, "expected '>'"},
      {"9census > wta", 0, 7, "invalid stage name"},
      {"census(label=\"abc)", 13, 5, "unterminated"},
      {"census(w=1;h=2)", 12, 1, "expected ',' or ')'"},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.text);
    const SpecError e = ExpectSpecError(c.text);
    EXPECT_EQ(e.span().position, c.position);
    EXPECT_EQ(e.span().length, c.length);
    EXPECT_NE(e.message().find(c.message_part), std::string::npos) << e.message();
  }
}

TEST(SpecParser, WhatShowsTheSpecWithACaretLine) {
  const SpecError e = ExpectSpecError("census > > wta");
  EXPECT_EQ(std::string(e.what()), "empty stage before '>'\n  census > > wta\n           ^");
  // Newlines in the spec are shown as spaces so the caret column stays right.
  const SpecError multi = ExpectSpecError("census\n> wta\n>");
  EXPECT_EQ(std::string(multi.what()),
            "trailing '>' with no stage after it\n  census > wta >\n  " + std::string(13, ' ') + "^");
}

TEST(SplitTopLevel, SplitsOnlyOutsideParenthesesAndQuotes) {
  const auto pieces = SplitTopLevel("census(w=9,h=7) > wta, sad ,x(l=\"a,b\")", ',');
  ASSERT_EQ(pieces.size(), 3u);
  EXPECT_EQ(pieces[0], "census(w=9,h=7) > wta");
  EXPECT_EQ(pieces[1], "sad");
  EXPECT_EQ(pieces[2], "x(l=\"a,b\")");
  EXPECT_EQ(SplitTopLevel("a", ',').size(), 1u);
}

}  // namespace
}  // namespace stereo
