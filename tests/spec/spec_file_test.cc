#include <chrono>
#include <cstdio>
#include <fstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <unistd.h>

#include "stereo/core/spec.h"
#include "test_stages.h"

namespace stereo {
namespace {

class SpecFileTest : public ::testing::Test {
 protected:
  void SetUp() override {
    char pattern[] = "/tmp/spec_file_test_XXXXXX";
    ASSERT_NE(mkdtemp(pattern), nullptr);
    dir_ = pattern;
  }
  void TearDown() override { std::system(("rm -rf '" + dir_ + "'").c_str()); }
  std::string Write(const std::string& name, const std::string& content) {
    const std::string path = dir_ + "/" + name;
    std::ofstream(path) << content;
    return path;
  }
  std::string dir_;
};

TEST_F(SpecFileTest, ReadsYamlWithAndWithoutHeader) {
  const std::string body =
      "stages:\n"
      "  - census: {w: 5, h: 3, scale: 0.25, label: \"a b\"}\n"
      "  - wta\n"
      "min_disp: -4\n"
      "max_disp: 60\n";
  for (const std::string& content : {body, "%YAML:1.0\n" + body}) {
    const PipelineSpec spec = LoadPipelineSpecFile(Write("p.yaml", content));
    ASSERT_EQ(spec.stages.size(), 2u);
    EXPECT_EQ(spec.ToString(), "census(w=5,h=3,scale=0.25,label=\"a b\") > wta");
    EXPECT_EQ(spec.text, spec.ToString());
    EXPECT_EQ(spec.min_disparity.value_or(0), -4);
    EXPECT_EQ(spec.max_disparity.value_or(0), 60);
    EXPECT_EQ(spec.name, "p");
    const StageRegistry registry = spec_test::MakeRegistry();
    EXPECT_EQ(BuildPipeline(spec, registry).size(), 2u);
  }
}

TEST_F(SpecFileTest, ReadsJsonWithBooleansAndAStringForm) {
  const PipelineSpec spec = LoadPipelineSpecFile(
      Write("p.json", "{\"stages\": [{\"census\": {\"w\": 7, \"flag\": true}}, \"wta\"], \"max_disp\": 32}"));
  EXPECT_EQ(spec.ToString(), "census(w=7,flag=1) > wta");
  EXPECT_FALSE(spec.min_disparity.has_value());
  EXPECT_EQ(spec.max_disparity.value_or(0), 32);
  const StageRegistry registry = spec_test::MakeRegistry();
  Pipeline p = BuildPipeline(spec, registry);
  EXPECT_TRUE(static_cast<const spec_test::CostStage&>(p.stage(0)).options_.flag);

  const PipelineSpec text = LoadPipelineSpecFile(Write("t.yml", "stages: \"census(w=3) > wta\"\n"));
  EXPECT_EQ(text.stages.size(), 2u);
  EXPECT_EQ(text.stages[0].options[0].second, "3");
}

// Found by fuzz_spec: OpenCV's YAML reader threw std::length_error on a flow map with an empty
// key. Our reader must report it as a FormatError at the offending ':'.
TEST_F(SpecFileTest, FlowMapWithAnEmptyKeyIsAPositionedFormatError) {
  const std::string path = Write("flow.yaml", "%YAML:1.0\nstages:\n  - census: { :w9, h: 7}\n");
  try {
    LoadPipelineSpecFile(path);
    FAIL() << "accepted a malformed flow map";
  } catch (const FormatError& e) {
    EXPECT_EQ(std::string(e.what()), "'" + path + "':3:15: expected a key before ':'");
  }
}

// Found by fuzz_spec: cv::FileStorage::Impl::open looped forever on this file (a control
// character in the first line, then a ',' starting a line), so `stereo match -p` hung. It must
// fail fast, at the control character.
TEST_F(SpecFileTest, InputThatHungOpenCvFailsFast) {
  const std::string bytes =
      "%YAML:1.0\002st)ges:\n  - census: {w: 9, h: 7}\n,  - sgm: {pauhs: 8}\n  - wta\nmax_disp: 64\n";
  const std::string path = Write("hang.yaml", bytes);
  const auto start = std::chrono::steady_clock::now();
  try {
    LoadPipelineSpecFile(path);
    FAIL() << "accepted the file";
  } catch (const FormatError& e) {
    EXPECT_EQ(std::string(e.what()), "'" + path + "':1:10: control character 0x02 is not allowed in a spec file");
  }
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count(), 1.0);
  // Without the control character the stray ',' line is the error.
  std::string fixed = bytes;
  fixed.replace(9, 4, "\nsta");
  try {
    LoadPipelineSpecFile(Write("hang2.yaml", fixed));
    FAIL() << "accepted the file";
  } catch (const FormatError& e) {
    EXPECT_EQ(std::string(e.what()), "'" + dir_ + "/hang2.yaml':4:1: unexpected ',' (quote text that starts with it)") << e.what();
  }
}

TEST_F(SpecFileTest, ErrorsNameTheFileAndPointIntoTheCanonicalText) {
  const std::string path = Write("bad.yaml", "stages:\n  - census: {w: 9, hh: 7}\n  - wta\n");
  const PipelineSpec spec = LoadPipelineSpecFile(path);
  const StageRegistry registry = spec_test::MakeRegistry();
  try {
    BuildPipeline(spec, registry);
    FAIL();
  } catch (const SpecError& e) {
    EXPECT_EQ(e.span().position, 11u);  // census(w=9,hh=7) > wta
    const std::string what = e.what();
    EXPECT_EQ(what.rfind(path + ": unknown option 'hh'", 0), 0u) << what;
    EXPECT_NE(what.find("\n  census(w=9,hh=7) > wta\n             ^^"), std::string::npos) << what;
  }
  try {
    LoadPipelineSpecFile(Write("syntax.yml", "stages: \"census(w=3 > wta\"\n"));
    FAIL();
  } catch (const SpecError& e) {
    EXPECT_EQ(e.span().position, 6u);
    EXPECT_EQ(std::string(e.what()).rfind(dir_ + "/syntax.yml: unclosed", 0), 0u) << e.what();
  }
}

TEST_F(SpecFileTest, RejectsSchemaMistakes) {
  EXPECT_THROW(LoadPipelineSpecFile(dir_ + "/missing.yaml"), IoError);
  EXPECT_THROW(LoadPipelineSpecFile(Write("x.txt", "stages: [wta]")), InvalidArgument);
  EXPECT_THROW(LoadPipelineSpecFile(Write("empty.yaml", "")), FormatError);
  EXPECT_THROW(LoadPipelineSpecFile(Write("nostages.yaml", "max_disp: 10\n")), FormatError);
  EXPECT_THROW(LoadPipelineSpecFile(Write("typo.yaml", "stages: [wta]\nmax_dsp: 10\n")), FormatError);
  EXPECT_THROW(LoadPipelineSpecFile(Write("range.yaml", "stages: [wta]\nmin_disp: 10\nmax_disp: 10\n")),
               FormatError);
  EXPECT_THROW(LoadPipelineSpecFile(Write("float.yaml", "stages: [wta]\nmax_disp: 1.5\n")), FormatError);
  EXPECT_THROW(LoadPipelineSpecFile(Write("broken.json", "{\"stages\": [\"wta\"")), FormatError);
  EXPECT_THROW(LoadPipelineSpecFile(Write("two.yaml", "stages:\n  - {a: 1, b: 2}\n")), FormatError);
  EXPECT_THROW(LoadPipelineSpecFile(Write("emptylist.json", "{\"stages\": []}")), FormatError);
  try {
    LoadPipelineSpecFile(Write("typo2.yaml", "stages: [wta]\nmax_dsp: 10\n"));
  } catch (const FormatError& e) {
    EXPECT_NE(std::string(e.what()).find("unknown key 'max_dsp'"), std::string::npos) << e.what();
  }
}

TEST_F(SpecFileTest, ReadsEveryYamlConstruct) {
  const std::string content =
      "\xEF\xBB\xBF%YAML 1.2\n"                       // byte order mark, directive
      "---\n"
      "# a comment line\n"
      "\n"
      "stages:   # block sequence at the key's own indentation\n"
      "- census: {w: 9, h: 7}\n"                          // flow map
      "-   sgm:\n"                                        // block map nested deeper
      "      paths: 8\n"
      "      label: \"say \\\"hi\\\"\\\\\\tx\"\n"         // double-quoted escapes
      "      note: 'it''s'\n"                             // single-quoted '' escape
      "      adaptive_p2: false\n"                        // boolean -> 0
      "      p2: 120.5   # trailing comment\n"
      "-\n"
      "    wta:\n"                                        // null options
      "- fill: []\n"                                      // empty options
      "- median: {}\n"
      "- [ignored]\n";
  // The last element is a sequence, which the schema rejects at its position.
  try {
    LoadPipelineSpecFile(Write("all.yaml", content));
    FAIL();
  } catch (const FormatError& e) {
    EXPECT_EQ(std::string(e.what()), "'" + dir_ + "/all.yaml':17:3: stages[5] must be a stage name or a one-key map {name: {option: value}}");
  }
  const std::string good = content.substr(0, content.size() - std::string("- [ignored]\n").size()) +
                           "min_disp: -0016\n"
                           "max_disp: null\n";
  const PipelineSpec spec = LoadPipelineSpecFile(Write("all.yaml", good));
  EXPECT_EQ(spec.ToString(),
            "census(w=9,h=7) > sgm(paths=8,label=\"say \\\"hi\\\"\\\\\tx\",note=\"it's\",adaptive_p2=0,p2=120.5) > "
            "wta > fill > median");
  EXPECT_EQ(spec.min_disparity.value_or(0), -16);
  EXPECT_FALSE(spec.max_disparity.has_value());

  // Flow sequences (across lines, with comments and a trailing comma), nested deeper indentation,
  // CRLF line ends, a plain text spec and quoted stage names.
  const PipelineSpec flow = LoadPipelineSpecFile(Write(
      "flow.yml", "stages: [census, {sgm: {paths: 4,\r\n   p1: 3}},  # c\r\n  'wta', \"fill\",]\r\nmax_disp: 48\r\n"));
  EXPECT_EQ(flow.ToString(), "census > sgm(paths=4,p1=3) > wta > fill");
  EXPECT_EQ(flow.max_disparity.value_or(0), 48);
  const PipelineSpec indented = LoadPipelineSpecFile(Write(
      "ind.yaml", "    stages:\n        - census:\n              w: 3\n        - wta: {subpixel: true}\n    max_disp: 8\n"));
  EXPECT_EQ(indented.ToString(), "census(w=3) > wta(subpixel=1)");
  const PipelineSpec text = LoadPipelineSpecFile(Write("text.yaml", "stages: census(w=9, h=7) > wta  # plain\n"));
  EXPECT_EQ(text.ToString(), "census(w=9,h=7) > wta");
  // JSON is (mostly) YAML too.
  const PipelineSpec json_as_yaml = LoadPipelineSpecFile(
      Write("j.yaml", "{\"stages\": [{\"census\": {\"w\": 5}}, \"wta\"], \"max_disp\": 16}\n"));
  EXPECT_EQ(json_as_yaml.ToString(), "census(w=5) > wta");
  EXPECT_EQ(json_as_yaml.max_disparity.value_or(0), 16);
}

TEST_F(SpecFileTest, ReadsEveryJsonConstruct) {
  const PipelineSpec spec = LoadPipelineSpecFile(Write(
      "all.json",
      "\n{ \"stages\" : [\n  {\"census\": {\"w\": 9, \"s\": -0.5e+2, \"on\": true, \"off\": false,\n"
      "               \"t\": \"a\\\"b\\\\c\\/d\\u00e9\\ud83d\\ude00\"}},\n"
      "  {\"wta\": null}, {\"fill\": {}}, \"median\"],\n"
      "  \"min_disp\": -8, \"max_disp\": null }\n"));
  EXPECT_EQ(spec.ToString(),
            "census(w=9,s=-0.5e+2,on=1,off=0,t=\"a\\\"b\\\\c/d\xC3\xA9\xF0\x9F\x98\x80\") > wta > fill > median");
  EXPECT_EQ(spec.min_disparity.value_or(0), -8);
  EXPECT_FALSE(spec.max_disparity.has_value());
}

// Each malformed file fails with "'path':LINE:COL: what".
TEST_F(SpecFileTest, MalformedFilesReportLineAndColumn) {
  struct Case {
    const char* name;
    std::string content;
    const char* where;  // LINE:COL
    const char* what;   // the start of the message after the position
  };
  const std::vector<Case> cases = {
      {"unbalanced.yaml", "stages:\n  - census: {w: 9, h: 7\n  - wta\n", "3:3", "found '-'; expected ',' or '}' to close the '{' at 2:13"},
      {"unclosed.yaml", "stages: [wta, sgm\n", "2:1", "unexpected end of file; expected ',' or ']' to close the '[' at 1:9"},
      {"extra.yaml", "stages: [wta]]\n", "1:14", "expected end of line, found ']'"},
      {"indent.yaml", "stages:\n  - census\n   - wta\n", "3:4", "bad indentation: expected '- ' at column 3"},
      {"dedent.yaml", "stages:\n  - census\n max_disp: 3\n", "3:2", "bad indentation: expected a key at column 1"},
      {"tab.yaml", "stages:\n\t- census\n", "2:1", "tab in indentation (indent with spaces only)"},
      {"tab2.yaml", "stages:\n  \t- census\n", "2:3", "tab in indentation"},
      {"dup.yaml", "stages: [wta]\nmax_disp: 4\nmax_disp: 5\n", "3:1", "duplicate key 'max_disp' (first at 2:1)"},
      {"dupflow.yaml", "stages:\n  - census: {w: 9, w: 7}\n", "2:20", "duplicate key 'w' (first at 2:14)"},
      {"dup.json", "{\"stages\": [\"wta\"],\n \"stages\": []}", "2:2", "duplicate key 'stages' (first at 1:2)"},
      {"comma.json", "{\"stages\": [\"wta\",]}", "1:19", "trailing comma before ']' (not allowed in JSON)"},
      {"comma2.json", "{\"stages\": [\"wta\"],}", "1:20", "trailing comma before '}' (not allowed in JSON)"},
      {"quote.yaml", "stages:\n  - census: {label: \"abc}\n", "2:21", "unterminated double-quoted string"},
      {"squote.yaml", "stages: ['wta]\n", "1:10", "unterminated single-quoted string"},
      {"quote.json", "{\"stages\": [\"wta]}\n", "1:13", "unterminated string"},
      {"escape.yaml", "stages: [\"a\\qb\"]\n", "1:12", "unknown escape"},
      {"colon.yaml", "stages:\n  - census: {w:9}\n", "2:15", "expected a space after ':'"},
      {"keyval.yaml", "stages: a: b\n", "1:10", "unexpected ':'"},
      {"dash.yaml", "stages: - wta\n", "1:9", "a block sequence cannot start on its key's line"},
      {"anchor.yaml", "stages: [&a wta]\n", "1:10", "anchors and aliases"},
      {"block.yaml", "stages: |\n  wta\n", "1:9", "block scalars"},
      {"directive.yaml", "%TAG ! x\nstages: [wta]\n", "1:1", "only a '%YAML:1.0' or '%YAML 1.2' directive"},
      {"version.yaml", "%YAML:2.0\nstages: [wta]\n", "1:7", "expected YAML version"},
      {"ctrl.yaml", "stages: [wta]\nmax_disp: 6\x01\n", "2:12", "control character 0x01"},
      {"cr.yaml", "stages: [wta]\rmax_disp: 6\n", "1:14", "carriage return without a line feed"},
      {"zero.json", "{\"stages\": [\"wta\"], \"max_disp\": 064}", "1:33", "leading zeros"},
      {"word.json", "{\"stages\": [wta]}", "1:13", "expected a value (object, array, string, number, true, false or null), found 'w'"},
      {"tail.json", "{\"stages\": [\"wta\"]} {}", "1:21", "expected end of file after the top-level value"},
      {"key.json", "{stages: [\"wta\"]}", "1:2", "expected a key in double quotes, found 's'"},
      {"scalar.yaml", "wta\n", "1:1", "top level must be a map with a 'stages' list"},
      {"unknown.yaml", "stages: [wta]\n\nmax_dsp: 10\n", "3:1", "unknown key 'max_dsp' (expected stages, min_disp, max_disp)"},
      {"float.yaml", "stages: [wta]\nmax_disp: 1.5\n", "2:11", "'max_disp' must be an integer, got '1.5'"},
      {"string.json", "{\"stages\": [\"wta\"], \"min_disp\": \"0\"}", "1:33", "'min_disp' must be an integer, got '0'"},
      {"huge.yaml", "stages: [wta]\nmax_disp: 99999999999\n", "2:11", "'max_disp' must be an integer"},
      {"name.yaml", "stages:\n  - wta\n  - \"census > sgm\"\n", "3:5", "stages[1]: stage name 'census > sgm' must be an identifier"},
      {"optname.json", "{\"stages\": [{\"sgm\": {\"p 1\": 3}}]}", "1:22", "stages[0] ('sgm'): option name 'p 1' must be an identifier"},
      {"optval.yaml", "stages:\n  - sgm: {paths: [8]}\n", "2:18", "stages[0] ('sgm'): option 'paths' must be a number, string or boolean"},
      {"opts.yaml", "stages:\n  - sgm: 8\n", "2:10", "stages[0] ('sgm'): options must be a map"},
      {"two.yaml", "stages:\n  - {a: 1, b: 2}\n", "2:5", "stages[0] must be a stage name or a one-key map"},
      {"map.yaml", "stages: {wta: 1}\n", "1:9", "'stages' must be a list of stages or a text spec, not a map"},
      {"empty.json", "{\"stages\": []}", "1:12", "'stages' is empty"},
      {"nostages.yaml", "# range only\nmax_disp: 10\n", "2:1", "missing 'stages' (a list of stages or a text spec)"},
      {"nullstages.yaml", "stages:\nmax_disp: 10\n", "1:8", "missing 'stages'"},
      {"range.yaml", "stages: [wta]\nmin_disp: 10\nmax_disp: 10\n", "3:11", "max_disp (10) must be greater than min_disp (10)"},
  };
  for (const Case& c : cases) {
    const std::string path = Write(c.name, c.content);
    try {
      LoadPipelineSpecFile(path);
      ADD_FAILURE() << c.name << " was accepted";
    } catch (const FormatError& e) {
      const std::string expected = "'" + path + "':" + c.where + ": " + c.what;
      EXPECT_EQ(std::string(e.what()).substr(0, expected.size()), expected) << c.name;
    }
  }
}

TEST_F(SpecFileTest, NestingIsCappedWithoutDeepRecursion) {
  // 32 levels (the root map and 31 '[') parse, and the schema then rejects the shape; the 33rd
  // level is a reader error at its bracket.
  const auto nested = [](int levels) { return std::string(levels, '[') + std::string(levels, ']'); };
  for (const char* ext : {".json", ".yaml"}) {
    const std::string ok = Write(std::string("ok") + ext, "{\"stages\": " + nested(31) + "}");
    try {
      LoadPipelineSpecFile(ok);
      FAIL();
    } catch (const FormatError& e) {
      EXPECT_NE(std::string(e.what()).find("stages[0] must be a stage name"), std::string::npos) << e.what();
    }
    const std::string deep = Write(std::string("deep") + ext, "{\"stages\": " + nested(32) + "}");
    try {
      LoadPipelineSpecFile(deep);
      FAIL();
    } catch (const FormatError& e) {
      EXPECT_EQ(std::string(e.what()), "'" + deep + "':1:43: nesting is deeper than 32 levels");
    }
    // A hostile depth fails the same way, long before the stack could overflow.
    const std::string hostile = Write(std::string("hostile") + ext, std::string(500000, '['));
    EXPECT_THROW(LoadPipelineSpecFile(hostile), FormatError);
  }
  // Block nesting counts too: "- - - ... wta" 33 deep.
  std::string block = "stages:\n";
  for (int i = 0; i < 32; ++i) block += "- ";
  const std::string path = Write("block.yaml", block + "wta\n");
  try {
    LoadPipelineSpecFile(path);
    FAIL();
  } catch (const FormatError& e) {
    EXPECT_EQ(std::string(e.what()), "'" + path + "':2:63: nesting is deeper than 32 levels");
  }
}

// Duplicate-key detection is O(n log n): a flow map with 60000 keys (about 0.6 MB) and a duplicate
// at the end fails within a second instead of comparing every pair (1.8e9 string compares).
TEST_F(SpecFileTest, ManyKeysStayFast) {
  std::string content = "{";
  for (int i = 0; i < 60000; ++i) content += "k" + std::to_string(i) + ": 0, ";
  const size_t duplicate = content.size();
  content += "k7: 1}\n";
  const std::string path = Write("many.yaml", content);
  const auto start = std::chrono::steady_clock::now();
  try {
    LoadPipelineSpecFile(path);
    FAIL();
  } catch (const FormatError& e) {
    EXPECT_EQ(std::string(e.what()), "'" + path + "':1:" + std::to_string(duplicate + 1) + ": duplicate key 'k7' (first at 1:51)");
  }
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count(), 1.0);
}

TEST_F(SpecFileTest, RejectsFilesOverOneMebibyte) {
  const std::string big = "stages: [wta]\n" + std::string((1 << 20), '#') + "\n";
  try {
    LoadPipelineSpecFile(Write("big.yaml", big));
    FAIL();
  } catch (const FormatError& e) {
    EXPECT_NE(std::string(e.what()).find("is larger than 1 MiB"), std::string::npos) << e.what();
  }
  // Just under the limit is fine (a long comment).
  const std::string fits = "stages: [wta]\n#" + std::string((1 << 20) - 16, 'x') + "\n";
  EXPECT_EQ(LoadPipelineSpecFile(Write("fits.yaml", fits)).stages.size(), 1u);
}

TEST_F(SpecFileTest, ResolveRecognisesFilesByExtension) {
  const std::string path = Write("r.json", "{\"stages\": [\"census\", \"wta\"]}");
  PresetRegistry presets;
  const PipelineSpec spec = ResolvePipelineSpec(path, presets);
  EXPECT_EQ(spec.source, path);
  EXPECT_EQ(spec.stages.size(), 2u);
}

}  // namespace
}  // namespace stereo
