#include <cstdio>
#include <fstream>
#include <string>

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

// Found by fuzz_spec: OpenCV's YAML reader throws std::length_error on a flow map with an empty
// key; that must surface as a FormatError naming the file, not escape as a foreign exception.
TEST_F(SpecFileTest, ReaderFailuresInsideOpenCvBecomeFormatErrors) {
  const std::string path = Write("flow.yaml", "%YAML:1.0\nstages:\n  - census: { :w9, h: 7}\n");
  try {
    LoadPipelineSpecFile(path);
    FAIL() << "accepted a malformed flow map";
  } catch (const FormatError& e) {
    EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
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

TEST_F(SpecFileTest, ResolveRecognisesFilesByExtension) {
  const std::string path = Write("r.json", "{\"stages\": [\"census\", \"wta\"]}");
  PresetRegistry presets;
  const PipelineSpec spec = ResolvePipelineSpec(path, presets);
  EXPECT_EQ(spec.source, path);
  EXPECT_EQ(spec.stages.size(), 2u);
}

}  // namespace
}  // namespace stereo
