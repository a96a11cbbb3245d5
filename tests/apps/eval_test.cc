// The eval engine's record keeping: summaries, the results JSON, merging, tables.
#include <cmath>
#include <cstdio>
#include <fstream>

#include <gtest/gtest.h>
#include <unistd.h>

#include "stereo/base/error.h"
#include "stereo/eval/eval.h"

namespace stereo::eval {
namespace {

SceneResult Result(const std::string& pipeline, const std::string& dataset, const std::string& scene,
                   double bad, double epe, double seconds) {
  SceneResult r;
  r.pipeline = pipeline;
  r.dataset = dataset;
  r.scene = dataset + "/" + scene;
  r.width = 10;
  r.height = 5;
  r.max_disparity = 16;
  r.seconds = seconds;
  r.metrics = {{"bad2.0_all", bad}, {"avgerr", epe}};
  return r;
}

EvalRun SampleRun() {
  EvalRun run;
  run.pipelines = {"sgm", "sad"};
  run.specs = {"census > sgm > wta", "ad > box > wta"};
  run.results = {Result("sad", "mb", "b", 20.0, 2.0, 0.5), Result("sgm", "mb", "b", 10.0, 1.0, 1.0),
                 Result("sgm", "mb", "a", 6.0, std::nan(""), 3.0), Result("sgm", "kitti", "x", 1.0 / 3.0, 0.1, 0.25)};
  return run;
}

TEST(EvalSummary, MeansOverScenesSkippingUndefinedFigures) {
  const std::vector<SummaryRow> rows = Summarize(SampleRun());
  ASSERT_EQ(rows.size(), 3u);
  // Datasets sorted by name, then pipelines in -p order.
  EXPECT_EQ(rows[0].dataset, "kitti");
  EXPECT_EQ(rows[1].dataset, "mb");
  EXPECT_EQ(rows[1].pipeline, "sgm");
  EXPECT_EQ(rows[2].pipeline, "sad");
  EXPECT_EQ(rows[1].num_scenes, 2u);
  ASSERT_EQ(rows[1].metrics.size(), 3u);
  EXPECT_DOUBLE_EQ(rows[1].metrics[0].second, 8.0);  // (6 + 10) / 2
  EXPECT_DOUBLE_EQ(rows[1].metrics[1].second, 1.0);  // NaN skipped: only scene b
  EXPECT_EQ(rows[1].metrics[2].first, "time_s");
  EXPECT_DOUBLE_EQ(rows[1].metrics[2].second, 2.0);
}

TEST(EvalResults, JsonRoundTripIsExact) {
  const EvalRun run = SampleRun();
  char name[] = "/tmp/eval_test_XXXXXX";
  const int fd = mkstemp(name);
  ASSERT_GE(fd, 0);
  close(fd);
  std::ofstream(name) << ResultsToJson(run);
  const EvalRun back = ReadResultsFile(name);
  std::remove(name);
  EXPECT_EQ(back.pipelines, run.pipelines);
  EXPECT_EQ(back.specs, run.specs);
  ASSERT_EQ(back.results.size(), run.results.size());
  for (size_t i = 0; i < run.results.size(); ++i) {
    EXPECT_EQ(back.results[i].scene, run.results[i].scene);
    EXPECT_EQ(back.results[i].seconds, run.results[i].seconds);
    ASSERT_EQ(back.results[i].metrics.size(), 2u);
    for (size_t m = 0; m < 2; ++m) {
      const double a = run.results[i].metrics[m].second, b = back.results[i].metrics[m].second;
      EXPECT_TRUE(a == b || (std::isnan(a) && std::isnan(b))) << a << " vs " << b;
    }
  }
  EXPECT_EQ(RenderTables(back, TableFormat::kMarkdown), RenderTables(run, TableFormat::kMarkdown));
}

TEST(EvalResults, MergeUnitesShardsAndRejectsConflicts) {
  const EvalRun full = SampleRun();
  EvalRun a = full, b = full;
  a.results = {full.results[0], full.results[3]};
  b.results = {full.results[1], full.results[2], full.results[3]};  // overlap agrees: fine
  const EvalRun merged = MergeRuns({a, b});
  EXPECT_EQ(merged.results.size(), 4u);
  EXPECT_EQ(RenderTables(merged, TableFormat::kCsv), RenderTables(full, TableFormat::kCsv));
  b.results[2].metrics[0].second = 99.0;
  EXPECT_THROW(MergeRuns({a, b}), FormatError);
}

TEST(EvalTables, MarkdownHasPerSceneAndSummaryTablesPerDataset) {
  const std::string table = RenderTables(SampleRun(), TableFormat::kMarkdown);
  EXPECT_NE(table.find("### kitti: per scene\n\n| pipeline | scene | bad2.0_all | avgerr | time_s |\n"),
            std::string::npos) << table;
  EXPECT_NE(table.find("| sgm | kitti/x | 0.333 | 0.100 | 0.250 |\n"), std::string::npos) << table;
  EXPECT_NE(table.find("| sgm | mb/a | 6.000 | n/a | 3.000 |\n| sgm | mb/b | 10.000 | 1.000 | 1.000 |\n"
                       "| sad | mb/b | 20.000 | 2.000 | 0.500 |\n"),
            std::string::npos) << table;
  EXPECT_NE(table.find("### mb: summary (mean over scenes)\n\n| pipeline | scenes | bad2.0_all | avgerr | time_s |\n"
                       "| --- | --- | --- | --- | --- |\n| sgm | 2 | 8.000 | 1.000 | 2.000 |\n"),
            std::string::npos) << table;
  const std::string json = RenderTables(SampleRun(), TableFormat::kJson);
  EXPECT_NE(json.find("\"avgerr\": \"nan\""), std::string::npos) << json;
  EXPECT_NE(json.find("{\"dataset\": \"mb\", \"pipeline\": \"sgm\", \"scenes\": 2"), std::string::npos) << json;
}

TEST(EvalOptions, RejectsBadShardsAndDuplicatePipelines) {
  EvalOptions options;
  std::string error;
  EXPECT_FALSE(options.IsValid(&error));
  options.data_roots = {"x"};
  options.pipelines = {ParsePipelineSpec("wta")};
  EXPECT_TRUE(options.IsValid(&error)) << error;
  options.shard_index = 2;
  options.shard_count = 2;
  EXPECT_FALSE(options.IsValid(&error));
  EXPECT_NE(error.find("2/2"), std::string::npos);
  options.shard_index = 0;
  options.pipelines.push_back(ParsePipelineSpec("wta"));
  EXPECT_FALSE(options.IsValid(&error));
  EXPECT_EQ(SafeLabel("census(w=9) > wta"), "census_w_9_wta");
  EXPECT_EQ(SafeLabel("..//"), "pipeline");
}

}  // namespace
}  // namespace stereo::eval
