// The one JSON reader/writer of stereo::base: values, strictness with byte offsets, limits, and
// that what the writer emits reads back to the same values.
#include <cmath>
#include <limits>
#include <string>

#include <gtest/gtest.h>

#include "stereo/base/json.h"

namespace stereo::json {
namespace {

SyntaxError ErrorOf(const std::string& text, const ParseOptions& options = {}) {
  try {
    Parse(text, options);
  } catch (const SyntaxError& e) {
    return e;
  }
  ADD_FAILURE() << "accepted: " << text;
  return SyntaxError(0, "");
}

TEST(Json, ParsesValuesWithOffsetsInFileOrder) {
  const Value v = Parse(R"( {"b": [1, -2.5e1, "x\u00e9\ud83d\ude00"], "a": {"t": true, "n": null}, "big": 12345678901234567890} )");
  ASSERT_TRUE(v.IsObject());
  EXPECT_EQ(v.offset, 1u);
  ASSERT_EQ(v.object.size(), 3u);
  EXPECT_EQ(v.object[0].first, "b");  // file order, not sorted
  EXPECT_EQ(v.key_offsets[0], 2u);
  const Value& b = *v.Find("b");
  ASSERT_EQ(b.array.size(), 3u);
  EXPECT_TRUE(b.array[0].is_integer);
  EXPECT_EQ(b.array[0].integer, 1);
  EXPECT_EQ(b.array[1].number, -25.0);
  EXPECT_FALSE(b.array[1].is_integer);
  EXPECT_EQ(b.array[1].string, "-2.5e1");
  EXPECT_EQ(b.array[1].offset, 11u);
  EXPECT_EQ(b.array[2].string, "x\xc3\xa9\xf0\x9f\x98\x80");
  EXPECT_TRUE(v.Find("a")->Find("t")->boolean);
  EXPECT_EQ(v.Find("a")->Find("n")->kind, Value::Kind::kNull);
  EXPECT_FALSE(v.Find("big")->is_integer) << "beyond int64";
  EXPECT_EQ(v.Find("missing"), nullptr);
}

TEST(Json, RejectsWhatRfc8259RejectsAtTheRightByte) {
  struct Case {
    std::string text;
    size_t offset;
    std::string detail;  // prefix
  };
  const Case cases[] = {
      {"{\"a\": 1,}", 8, "trailing comma before '}'"},
      {"[1, 2,]", 6, "trailing comma before ']'"},
      {"{\"a\": 1, \"a\": 2}", 9, "duplicate key 'a' (first at byte 1)"},
      {"[01]", 1, "leading zeros are not allowed"},
      {"[1.]", 3, "expected a digit after '.'"},
      {"\"a\tb\"", 2, "control character 0x09 (tab) inside a string"},
      {"\"a\x01\"", 2, "control character 0x01 inside a string"},
      {"\"abc", 0, "unterminated string"},
      {"\"\\ud800\"", 1, "high surrogate in \\u escape without a low one"},
      {"\"\\q\"", 1, "unknown escape \\q"},
      {"{} x", 3, "expected end of file after the top-level value, found trailing 'x'"},
      {"// c\n{}", 0, "expected a value"},
      {"{a: 1}", 1, "expected a key in double quotes, found 'a'"},
      {"[1 2]", 3, "found '2'; expected ',' or ']' to close the array opened at byte 0"},
      {"", 0, "expected a JSON value"},
      {"\xEF\xBB\xBF{}", 0, "expected a value"},
  };
  for (const Case& c : cases) {
    const SyntaxError e = ErrorOf(c.text);
    EXPECT_EQ(e.offset(), c.offset) << c.text << ": " << e.detail();
    EXPECT_EQ(e.detail().substr(0, c.detail.size()), c.detail) << c.text;
    EXPECT_EQ(std::string(e.what()), "JSON: " + e.detail() + " at byte " + std::to_string(e.offset()));
  }
}

TEST(Json, OptionsBoundNestingDescribeOffsetsAndSkipABom) {
  ParseOptions options;
  options.max_depth = 3;
  EXPECT_NO_THROW(Parse("[[[]]]", options));
  const SyntaxError deep = ErrorOf("[[[[]]]]", options);
  EXPECT_EQ(deep.offset(), 3u);
  EXPECT_EQ(deep.detail(), "nesting is deeper than 3 levels");
  // A million '[' fail at the cap instead of recursing a million deep.
  EXPECT_EQ(ErrorOf(std::string(1000000, '[')).offset(), 64u);
  options.describe_offset = [](size_t at) { return "@" + std::to_string(at); };
  EXPECT_EQ(ErrorOf("{\"k\": 1, \"k\": 2}", options).detail(), "duplicate key 'k' (first at @1)");
  options.allow_bom = true;
  EXPECT_TRUE(Parse("\xEF\xBB\xBF{}", options).IsObject());
  options.max_depth = 0;
  EXPECT_THROW(Parse("{}", options), InvalidArgument);
}

TEST(Json, WrittenTextReadsBackToTheSameValues) {
  std::string s;
  for (int c = 1; c < 128; ++c) s += static_cast<char>(c);
  s += "\xc3\xa9";
  EXPECT_EQ(Parse(Quote(s)).string, s);
  for (double v : {0.0, -0.0, 1.0 / 3.0, 1e-300, 6.02214076e23, -123456.789, std::numeric_limits<double>::max(),
                   std::numeric_limits<double>::denorm_min()}) {
    const Value parsed = Parse(Number(v));
    double back = 1.0;
    ASSERT_TRUE(ReadNumber(parsed, &back)) << Number(v);
    EXPECT_EQ(back, v) << Number(v);
  }
  EXPECT_EQ(Number(0.1), "0.1");
  double back = 0.0;
  ASSERT_TRUE(ReadNumber(Parse(Number(std::nan(""))), &back));
  EXPECT_TRUE(std::isnan(back));
  ASSERT_TRUE(ReadNumber(Parse(Number(-HUGE_VAL)), &back));
  EXPECT_EQ(back, -HUGE_VAL);
  EXPECT_FALSE(ReadNumber(Parse("\"1.5\""), &back)) << "numbers in strings are not numbers";
  EXPECT_FALSE(ReadNumber(Parse("true"), &back));
}

}  // namespace
}  // namespace stereo::json
