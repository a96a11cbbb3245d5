// stereo::ablate: config expansion, perturbations, the content-hash cell cache, shards + merge,
// and the `stereo ablate` command end to end (synthetic Middlebury-2014-layout scenes).
#include <cmath>
#include <cstdlib>
#include <set>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "cli_test_util.h"
#include "stereo/ablate/ablate.h"
#include "stereo/base/error.h"
#include "stereo/stages/builtin.h"

namespace stereo::ablate {
namespace {

using cli_test::TempDir;
using cli_test::WriteText;

// Two synthetic scenes under <dir>/data and a config that names them relative to itself.
std::string WriteSetup(const TempDir& dir, const std::string& extra) {
  std::system(("mkdir -p '" + dir / "data/SceneA" + "' '" + dir / "data/SceneB" + "'").c_str());
  cli_test::WriteMiddlebury2014Scene(dir / "data/SceneA", 5, 32);
  cli_test::WriteMiddlebury2014Scene(dir / "data/SceneB", 6, 32);
  const std::string config = dir / "grid.yaml";
  WriteText(config,
            "datasets: [data/SceneA, data/SceneB]\n"
            "variants:\n"
            "  - {label: ad, spec: \"ad > box(r=2) > wta\"}\n"
            "  - label: census\n"
            "    spec: \"census(w=5,h=5) > box > wta\"\n"
            "    sweep: {box.r: [1, 3]}\n" +
                extra);
  return config;
}

TEST(AblateConfig, ExpandsSweepsAndResolvesPaths) {
  RegisterBuiltinStages();
  TempDir dir;
  const AblateConfig c = LoadAblateConfig(WriteSetup(dir, "perturbations: [none, illum(0.5)]\nmax_disp: 24\n"));
  ASSERT_EQ(c.variants.size(), 3u);
  EXPECT_EQ(c.variants[0].label, "ad");
  EXPECT_EQ(c.variants[1].label, "census box.r=1");
  EXPECT_EQ(c.variants[2].label, "census box.r=3");
  EXPECT_EQ(c.variants[2].spec.ToString(), "census(w=5,h=5) > box(r=3) > wta");
  EXPECT_EQ(c.data_roots[0], dir / "data/SceneA");
  ASSERT_EQ(c.perturbations.size(), 2u);
  EXPECT_EQ(c.perturbations[1].label, "illum(0.5)");
  EXPECT_EQ(*c.max_disparity, 24);
}

TEST(AblateConfig, MistakesNameTheFileAndTheProblem) {
  RegisterBuiltinStages();
  TempDir dir;
  auto expect = [&](const std::string& text, const std::string& part) {
    WriteText(dir / "bad.yaml", text);
    try {
      LoadAblateConfig(dir / "bad.yaml");
      ADD_FAILURE() << "no error for: " << text;
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(part), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find("bad.yaml"), std::string::npos) << e.what();
    }
  };
  expect("datasets: [x]\nvariants: [sgm]\ncolour: 1\n", "unknown key 'colour'");
  expect("variants: [sgm]\n", "missing 'datasets'");
  expect("datasets: [x]\nvariants: []\n", "non-empty sequence");
  expect("datasets: [x]\nvariants: [\"censsus > wta\"]\n", "censsus");
  expect("datasets: [x]\nvariants:\n  - {spec: \"ad > wta\", sweep: {sgm.p1: [1]}}\n", "no stage 'sgm'");
  expect("datasets: [x]\nvariants:\n  - {spec: \"ad > box > wta\", sweep: {box.r: [99]}}\n", "box.r=99");
  expect("datasets: [x]\nvariants: [sgm, sgm]\n", "used twice");
  expect("datasets: [x]\nvariants: [sgm]\nperturbations: [fog(1)]\n", "unknown kind 'fog'");
}

TEST(AblatePerturb, FormulasAndDeterministicNoise) {
  cv::Mat m(2, 2, CV_32FC3, cv::Scalar(100, 50, 200));
  Image color = Image::FromMat(m, "test");
  // illum: the luma moves by (s - 1) * Y, the chroma differences stay.
  const Image lit = Perturb(color, ParsePerturbation("illum(0.5)"), 1);
  const float luma = 0.114f * 100 + 0.587f * 50 + 0.299f * 200;
  EXPECT_NEAR(lit.pixels.at<cv::Vec3f>(0, 0)[0], 100 - 0.5f * luma, 1e-3);
  EXPECT_NEAR(lit.pixels.at<cv::Vec3f>(0, 0)[2] - lit.pixels.at<cv::Vec3f>(0, 0)[0], 100.0f, 1e-3);
  const Image shifted = Perturb(color, ParsePerturbation("color(10,0,100)"), 1);
  EXPECT_FLOAT_EQ(shifted.pixels.at<cv::Vec3f>(1, 1)[0], 110.0f);
  EXPECT_FLOAT_EQ(shifted.pixels.at<cv::Vec3f>(1, 1)[2], 255.0f);  // clamped
  EXPECT_NEAR(Perturb(color, ParsePerturbation("gamma(2)"), 1).pixels.at<cv::Vec3f>(0, 0)[1], 255.0f * (50 / 255.0f) * (50 / 255.0f), 1e-3);
  EXPECT_FLOAT_EQ(Perturb(color, ParsePerturbation("haze(0.5,0)"), 1).pixels.at<cv::Vec3f>(0, 0)[0], 50.0f);
  EXPECT_FLOAT_EQ(Perturb(color, ParsePerturbation("gain(1.5)"), 1).pixels.at<cv::Vec3f>(0, 0)[1], 75.0f);
  const Image n1 = Perturb(color, ParsePerturbation("noise(5)"), 42), n2 = Perturb(color, ParsePerturbation("noise(5)"), 42);
  const Image n3 = Perturb(color, ParsePerturbation("noise(5)"), 43);
  EXPECT_EQ(cv::norm(n1.pixels, n2.pixels, cv::NORM_INF), 0.0);
  EXPECT_GT(cv::norm(n1.pixels, n3.pixels, cv::NORM_INF), 0.0);
  EXPECT_GT(cv::norm(n1.pixels, color.pixels, cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::norm(Perturb(color, ParsePerturbation("none"), 1).pixels, color.pixels, cv::NORM_INF), 0.0);
  EXPECT_THROW(ParsePerturbation("illum(-1)"), InvalidArgument);
  EXPECT_THROW(ParsePerturbation("color(1,2)"), InvalidArgument);
  EXPECT_THROW(ParsePerturbation("noise(x)"), InvalidArgument);
  EXPECT_THROW(ParsePerturbation("haze(2)"), InvalidArgument);
}

TEST(AblateHash, IsFnv1a64) {
  EXPECT_EQ(HashHex(""), "cbf29ce484222325");
  EXPECT_EQ(HashHex("a"), "af63dc4c8601ec8c");
}

TEST(AblateRun, CacheHitsGiveIdenticalTablesAndShardsMergeToTheFullRun) {
  RegisterBuiltinStages();
  TempDir dir;
  const AblateConfig config = LoadAblateConfig(WriteSetup(dir, "perturbations: [none, noise(4)]\nmax_disp: 32\n"));
  AblateOptions options;
  options.cache_dir = dir / "cache";
  const AblateRun first = RunAblation(config, options);
  ASSERT_EQ(first.cells.size(), 2u * 3u * 2u);
  ASSERT_EQ(first.rows.size(), 6u);
  EXPECT_EQ(first.rows[1], "ad @ noise(4)");
  for (const CellResult& c : first.cells) {
    EXPECT_FALSE(c.from_cache);
    EXPECT_TRUE(std::isfinite(c.epe)) << c.row;
    EXPECT_GE(c.bad1, c.bad2);
    EXPECT_GE(c.bad2, c.bad3);
  }
  // The noise makes a difference, i.e. the perturbation really reaches the pipeline.
  EXPECT_NE(first.cells[0].epe, first.cells[2].epe);
  size_t hits = 0;
  options.progress = [&](size_t, size_t, const CellResult& c) { hits += c.from_cache; };
  const AblateRun second = RunAblation(config, options);
  EXPECT_EQ(hits, first.cells.size());
  for (TableFormat f : {TableFormat::kMarkdown, TableFormat::kCsv, TableFormat::kJson}) {
    EXPECT_EQ(RenderAblation(second, f, true), RenderAblation(first, f, true));
  }
  AblateOptions no_cache;
  const AblateRun fresh = RunAblation(config, no_cache);
  EXPECT_EQ(RenderAblation(fresh, TableFormat::kMarkdown, false), RenderAblation(first, TableFormat::kMarkdown, false));
  EXPECT_NE(RenderAblation(first, TableFormat::kMarkdown, true), RenderAblation(first, TableFormat::kMarkdown, false));

  // Shards 0/2 and 1/2 (no cache) merge into the full table; the JSON form reads back.
  std::vector<AblateRun> parts;
  for (int i = 0; i < 2; ++i) {
    AblateOptions shard;
    shard.shard_index = i;
    shard.shard_count = 2;
    const AblateRun part = RunAblation(config, shard);
    EXPECT_EQ(part.cells.size(), 6u);
    WriteText(dir / ("s" + std::to_string(i) + ".json"), RenderAblation(part, TableFormat::kJson, false));
    parts.push_back(ReadAblationResults(dir / ("s" + std::to_string(i) + ".json")));
  }
  EXPECT_EQ(RenderAblation(MergeAblations(parts), TableFormat::kJson, false),
            RenderAblation(first, TableFormat::kJson, false));
  // Disagreeing duplicates are an error.
  AblateRun tampered = parts[0];
  tampered.cells[0].epe += 1.0;
  EXPECT_THROW(MergeAblations({parts[0], parts[1], tampered}), FormatError);
}

TEST(AblateRun, KeyChangesWithSpecSceneBytesAndPerturbation) {
  RegisterBuiltinStages();
  TempDir dir;
  const AblateConfig config = LoadAblateConfig(WriteSetup(dir, "max_disp: 32\n"));
  AblateOptions options;
  options.cache_dir = dir / "cache";
  const AblateRun a = RunAblation(config, options);
  std::set<std::string> keys;
  for (const CellResult& c : a.cells) keys.insert(c.key);
  EXPECT_EQ(keys.size(), a.cells.size());  // every cell its own key
  // New scene bytes: new keys, so nothing is taken from the cache.
  cli_test::WriteMiddlebury2014Scene(dir / "data/SceneA", 99, 32);
  size_t hits = 0;
  options.progress = [&](size_t, size_t, const CellResult& c) { hits += c.from_cache; };
  RunAblation(config, options);
  EXPECT_EQ(hits, 3u);  // only SceneB's three cells
}

TEST(AblateCli, SecondRunIsByteIdenticalAndNoCacheMatchesWithoutTiming) {
  TempDir dir;
  WriteSetup(dir, "max_disp: 32\n");
  const auto run1 = cli_test::RunStereo("ablate grid.yaml --cache c", dir.path());
  ASSERT_EQ(run1.exit_code, 0) << run1.err;
  EXPECT_NE(run1.out.find("| census box.r=3 | 2 |"), std::string::npos) << run1.out;
  const auto run2 = cli_test::RunStereo("ablate grid.yaml --cache c", dir.path());
  ASSERT_EQ(run2.exit_code, 0) << run2.err;
  EXPECT_EQ(run2.out, run1.out);
  EXPECT_NE(run2.err.find("(cached)"), std::string::npos) << run2.err;
  const auto cached = cli_test::RunStereo("ablate grid.yaml --cache c --no-timing --csv", dir.path());
  const auto fresh = cli_test::RunStereo("ablate grid.yaml --no-cache --no-timing --csv", dir.path());
  ASSERT_EQ(fresh.exit_code, 0) << fresh.err;
  EXPECT_EQ(fresh.out, cached.out);
  const auto bad = cli_test::RunStereo("ablate missing.yaml", dir.path());
  EXPECT_EQ(bad.exit_code, 1);
  EXPECT_NE(bad.err.find("missing.yaml"), std::string::npos) << bad.err;
  const auto usage = cli_test::RunStereo("ablate grid.yaml --shard 3/2", dir.path());
  EXPECT_EQ(usage.exit_code, 2);
}

}  // namespace
}  // namespace stereo::ablate

namespace stereo::ablate {
namespace {

// The report loads in headless Chromium and every image decodes (skipped without chromium),
// including the neighbour pictures (Figure 5) of the two learned refinement presets.
TEST(AblateReport, RendersInHeadlessChromiumWithEveryImageDecoded) {
  TempDir dir;
  WriteSetup(dir, "  - {label: dsr, spec: sgm+dsr}\n  - {label: csr, spec: sgm+csr}\nmax_disp: 32\n");
  const auto run = cli_test::RunStereo("ablate grid.yaml --no-cache --report rep", dir.path());
  ASSERT_EQ(run.exit_code, 0) << run.err;
  const std::string html = cli_test::ReadText(dir / "rep/index.html");
  EXPECT_EQ(html.find("src=\"http"), std::string::npos);  // self-contained
  EXPECT_EQ(html.find("src=\"file"), std::string::npos);
  EXPECT_NE(html.find("<th>bad-2</th>"), std::string::npos);
  // Per scene: left + (disparity, error) per row + one neighbour picture per CSR / DSR row.
  const size_t expected = 2 * (1 + 2 * 5 + 2);
  size_t images = 0;
  for (size_t at = html.find("<img "); at != std::string::npos; at = html.find("<img ", at + 1)) ++images;
  EXPECT_EQ(images, expected);
  for (const char* alt : {"alt=\"dsr neighbours\"", "alt=\"csr neighbours\""}) {
    EXPECT_NE(html.find(alt), std::string::npos) << alt;
  }
  EXPECT_EQ(html.find("alt=\"ad neighbours\""), std::string::npos);  // classical rows have none
  const char* chromium = nullptr;
  for (const char* path : {"/usr/bin/chromium", "/usr/bin/chromium-browser"}) {
    if (cli_test::Exists(path)) chromium = path;
  }
  if (chromium == nullptr) GTEST_SKIP() << "chromium not installed";
  const std::string command = "timeout 120 " + std::string(chromium) +
                              " --headless --no-sandbox --disable-gpu --dump-dom 'file://" + dir / "rep/index.html" +
                              "' 2>/dev/null > '" + dir / "dom.html" + "'";
  ASSERT_EQ(std::system(command.c_str()), 0);
  const std::string dom = cli_test::ReadText(dir / "dom.html");
  EXPECT_NE(dom.find("images: " + std::to_string(expected) + " decoded, 0 failed"), std::string::npos)
      << dom.substr(0, 400);
}

}  // namespace
}  // namespace stereo::ablate
