// End-to-end tests of the `stereo` binary: outputs, exit codes and messages.
#include <cmath>
#include <cstdlib>
#include <algorithm>
#include <sstream>

#include <gtest/gtest.h>

#include "cli_test_util.h"
#include "stereo/core/io.h"
#include "stereo/core/registry.h"
#include "stereo/core/spec.h"
#include "stereo/stages/builtin.h"

namespace stereo::cli_test {
namespace {

// Fraction of non-occluded pixels whose estimate is within 1 px of the GT.
double FractionWithin1px(const DisparityMap& estimate, const datasets::SyntheticPair& pair) {
  size_t good = 0, total = 0;
  for (int y = 0; y < estimate.height(); ++y) {
    for (int x = 0; x < estimate.width(); ++x) {
      if (pair.nonoccluded.at<uint8_t>(y, x) != 255) continue;
      ++total;
      const float d = estimate.at(y, x);
      if (DisparityMap::IsValid(d) && std::fabs(d - pair.ground_truth.at(y, x)) <= 1.0f) ++good;
    }
  }
  return total ? static_cast<double>(good) / total : 0.0;
}

TEST(StereoMatch, WritesPfmAndKittiPngThatAgreeWithTheGroundTruth) {
  TempDir dir;
  const datasets::SyntheticPair pair = WritePair(dir.path(), 7);
  const RunResult r = RunStereo("match left.png right.png -p sad --max-disp 24 -o d.pfm --color c.png --threads 1", dir.path());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.out.find("ad"), std::string::npos);
  EXPECT_NE(r.out.find("total"), std::string::npos);
  EXPECT_NE(r.out.find("peak RSS"), std::string::npos);
  const DisparityMap pfm = io::ReadDisparity(dir / "d.pfm");
  ASSERT_EQ(pfm.width(), 131);
  ASSERT_EQ(pfm.height(), 97);
  EXPECT_GT(FractionWithin1px(pfm, pair), 0.9);
  const cv::Mat color = io::ReadImageRaw(dir / "c.png");
  EXPECT_EQ(color.cols, 131);
  EXPECT_EQ(color.channels(), 3);

  const RunResult png = RunStereo("match left.png right.png -p sad --max-disp 24 -o d.png --threads 2", dir.path());
  ASSERT_EQ(png.exit_code, 0) << png.output;
  const DisparityMap kitti = io::ReadKittiDisparity(dir / "d.png");
  size_t compared = 0;
  for (int y = 0; y < pfm.height(); ++y) {
    for (int x = 0; x < pfm.width(); ++x) {
      const float a = pfm.at(y, x), b = kitti.at(y, x);
      ASSERT_EQ(DisparityMap::IsValid(a), DisparityMap::IsValid(b)) << x << "," << y;
      if (!DisparityMap::IsValid(a)) continue;
      // Same result for 1 and 2 threads, up to the PNG's 1/256 quantisation.
      ASSERT_NEAR(a, b, 0.5f / 256.0f + 1e-6f) << x << "," << y;
      ++compared;
    }
  }
  EXPECT_GT(compared, 131u * 97u / 2);
}

TEST(StereoMatch, RunsTheDefaultPipelineWithoutP) {
  TempDir dir;
  const datasets::SyntheticPair pair = WritePair(dir.path(), 6);
  RegisterBuiltinStages();
  const RunResult r = RunStereo("match left.png right.png --max-disp 24 -o d.pfm", dir.path());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const std::string expected = ParsePipelineSpec(PresetRegistry::Global().Find(DefaultPresetName())->spec).ToString();
  EXPECT_NE(r.out.find("pipeline  " + expected + "\n"), std::string::npos) << r.out;
  EXPECT_GT(FractionWithin1px(io::ReadDisparity(dir / "d.pfm"), pair), 0.9);
}

TEST(StereoMatch, AcceptsASpecFileWithItsOwnRange) {
  TempDir dir;
  WritePair(dir.path(), 8);
  WriteText(dir / "p.yaml", "stages:\n  - ad\n  - box: {r: 2}\n  - wta\nmax_disp: 22\n");
  const RunResult r = RunStereo("match left.png right.png -p p.yaml -o d.pfm", dir.path());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.out.find("range [0, 22)"), std::string::npos) << r.out;
  const RunResult flag = RunStereo("match left.png right.png -p p.yaml --max-disp 30 -o d.pfm", dir.path());
  EXPECT_NE(flag.out.find("range [0, 30)"), std::string::npos) << flag.out;
}

TEST(StereoMatch, InputErrorsExitNonZeroNamingTheCulprit) {
  TempDir dir;
  WritePair(dir.path(), 9);
  datasets::SyntheticOptions small;
  small.width = 100;
  io::WriteImage(dir / "small.png", datasets::MakeSyntheticPair(small).right.ToU8());
  WriteText(dir / "corrupt.png", std::string("\x89PNG\r\n\x1a\n", 8) + "this is not a png body");

  RunResult r = RunStereo("match left.png missing.png -p sad -o d.pfm", dir.path());
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("missing.png"), std::string::npos) << r.err;

  r = RunStereo("match left.png small.png -p sad -o d.pfm", dir.path());
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("131x97"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("100x97"), std::string::npos) << r.err;

  r = RunStereo("match left.png corrupt.png -p sad -o d.pfm", dir.path());
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("corrupt.png"), std::string::npos) << r.err;

  r = RunStereo("match left.png right.png -p sad --max-memory 1k -o d.pfm", dir.path());
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("memory budget is 1024 bytes"), std::string::npos) << r.err;
  EXPECT_FALSE(Exists(dir / "d.pfm"));

  r = RunStereo("match left.png right.png -p sad --weights none.safetensors", dir.path());
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("none.safetensors"), std::string::npos) << r.err;

  r = RunStereo("match left.png right.png -p sad --max-disp 200 -o d.pfm", dir.path());
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("wider than the image"), std::string::npos) << r.err;
  EXPECT_FALSE(Exists(dir / "d.pfm"));
}

TEST(StereoMatch, SpecErrorsShowTheCaret) {
  TempDir dir;
  WritePair(dir.path(), 10);
  RunResult r = RunStereo("match left.png right.png -p 'ad > boxx(r=3) > wta'", dir.path());
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("unknown stage 'boxx' (did you mean 'box'?)"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("\n  ad > boxx(r=3) > wta\n       ^^^^\n"), std::string::npos) << r.err;

  r = RunStereo("match left.png right.png -p 'ad > box(radius=3) > wta'", dir.path());
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("unknown option 'radius' for stage 'box'"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("\n           ^^^^^^\n"), std::string::npos) << r.err;

  r = RunStereo("match left.png right.png -p 'ad > box(r=x) > wta'", dir.path());
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("\n             ^\n"), std::string::npos) << r.err;
}

TEST(StereoMatch, NothingIsWrittenWhenAnyOutputIsUnwritable) {
  TempDir dir;
  WritePair(dir.path(), 11);
  RunResult r = RunStereo("match left.png right.png -p sad -o d.pfm --color nodir/c.png", dir.path());
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("nodir"), std::string::npos) << r.err;
  EXPECT_FALSE(Exists(dir / "d.pfm"));
  r = RunStereo("match left.png right.png -p sad -o nodir/d.pfm", dir.path());
  EXPECT_EQ(r.exit_code, 1);
  r = RunStereo("match left.png right.png -p sad -o d.txt", dir.path());
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find(".pfm or .png"), std::string::npos) << r.err;
  // KITTI PNGs cannot hold negative disparities: refused before running.
  r = RunStereo("match left.png right.png -p sad --min-disp -4 --max-disp 20 -o d.png", dir.path());
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_FALSE(Exists(dir / "d.png"));
  // No temporary files left behind either.
  EXPECT_EQ(RunStereo("match left.png right.png -p sad -o d.pfm --color c.png", dir.path()).exit_code, 0);
  const RunResult ls = RunStereo("stages >/dev/null; ls -a", dir.path());
  EXPECT_EQ(ls.out.find(".tmp"), std::string::npos) << ls.out;
}

TEST(StereoCli, CommandLineMistakesExitWithTwo) {
  TempDir dir;
  EXPECT_EQ(RunStereo("", dir.path()).exit_code, 2);
  EXPECT_EQ(RunStereo("frobnicate", dir.path()).exit_code, 2);
  RunResult r = RunStereo("match a.png b.png --bogus", dir.path());
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("unknown flag '--bogus'"), std::string::npos) << r.err;
  r = RunStereo("match a.png b.png --max-disp", dir.path());
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("--max-disp needs a value"), std::string::npos) << r.err;
  r = RunStereo("match a.png b.png --max-disp ten", dir.path());
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("expected an integer, got 'ten'"), std::string::npos) << r.err;
  r = RunStereo("match a.png", dir.path());
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("missing RIGHT"), std::string::npos) << r.err;
  r = RunStereo("match a.png b.png --max-memory 12X", dir.path());
  EXPECT_EQ(r.exit_code, 2);
  for (const char* command : {"match", "eval", "stages", "presets", "viz", "bench"}) {
    const RunResult help = RunStereo(std::string(command) + " --help", dir.path());
    EXPECT_EQ(help.exit_code, 0) << command;
    EXPECT_NE(help.out.find("usage: stereo " + std::string(command)), std::string::npos) << command;
  }
  EXPECT_NE(RunStereo("match --help", dir.path()).out.find("--max-disp N"), std::string::npos);
}

TEST(StereoStages, ListsEveryRegisteredStageAndPreset) {
  TempDir dir;
  const RunResult r = RunStereo("stages", dir.path());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  RegisterBuiltinStages();
  const auto stages = StageRegistry::Global().List();
  ASSERT_GE(stages.size(), 3u);
  for (const StageInfo* info : stages) {
    const std::string head = info->name + "  [" + StageKindName(info->kind) + "]";
    EXPECT_TRUE(r.out.rfind(head, 0) == 0 || r.out.find("\n" + head) != std::string::npos) << info->name;
    for (const OptionInfo& o : info->options) {
      EXPECT_NE(r.out.find("    " + o.key + " "), std::string::npos) << info->name << "." << o.key;
    }
  }
  const RunResult presets = RunStereo("presets", dir.path());
  ASSERT_EQ(presets.exit_code, 0);
  for (const Preset& p : PresetRegistry::Global().List()) {
    EXPECT_NE(presets.out.find(p.spec), std::string::npos) << p.name;
  }
  EXPECT_NE(PresetRegistry::Global().Find("sad"), nullptr);
  RegisterBuiltinStages();  // idempotent: no "registered twice"
  EXPECT_EQ(StageRegistry::Global().List().size(), stages.size());
  EXPECT_EQ(DefaultPresetName(), PresetRegistry::Global().Find("sgm") ? "sgm" : "sad");
}

TEST(StereoViz, PrintsEpeAndWritesMaps) {
  TempDir dir;
  const datasets::SyntheticPair pair = WritePair(dir.path(), 12);
  io::WriteDisparity(dir / "gt.pfm", pair.ground_truth);
  DisparityMap estimate;
  estimate.values = pair.ground_truth.values + 0.5f;  // EPE exactly 0.5, no pixel bad at 2 px
  estimate.at(0, 0) = DisparityMap::kInvalid;         // one missing estimate: bad
  io::WriteDisparity(dir / "est.pfm", estimate);
  const RunResult r = RunStereo("viz est.pfm --gt gt.pfm -o v.png", dir.path());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.out.find("EPE        0.5000 px"), std::string::npos) << r.out;
  char bad[64];
  std::snprintf(bad, sizeof(bad), "bad-2.0    %.2f%%", 100.0 / (131 * 97));
  EXPECT_NE(r.out.find(bad), std::string::npos) << r.out;
  EXPECT_TRUE(Exists(dir / "v.png"));
  EXPECT_TRUE(Exists(dir / "v_error.png"));
}

TEST(StereoBench, JsonHasPipelineStagesAndBothBaselines) {
  TempDir dir;
  WritePair(dir.path(), 13, 96, 64);
  const RunResult r = RunStereo("bench left.png right.png -p 'ad > box(r=1) > wta' --max-disp 16 --runs 1 --json", dir.path());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  for (const char* key : {"\"median_ms\": ", "\"stages\": {\"ad\": ", "\"box\": ", "\"wta\": ",
                          "\"baseline\": {\"sgbm_3way\": {\"median_ms\": ", "\"hh\": {\"median_ms\": ",
                          "\"ms_per_mpix_disp\": ", "\"peak_rss_bytes\": "}) {
    EXPECT_NE(r.out.find(key), std::string::npos) << key << " in " << r.out;
  }
  // The machine's copy bandwidth, measured for every pipeline (a memory speed in GB/s).
  const size_t at = r.out.find("\"copy_gbs\": ");
  ASSERT_NE(at, std::string::npos) << r.out;
  const double gbs = std::atof(r.out.c_str() + at + 12);
  EXPECT_GT(gbs, 0.1) << r.out;
  EXPECT_LT(gbs, 10000.0) << r.out;
}

// census > sgm > wta runs fused unless --no-fuse; bench then times the staged chain too and
// prints the DRAM estimate, match marks the fused step. Both runs give the same file.
TEST(StereoBench, FusedChainReportsStagedFiguresAndNoFuseTurnsItOff) {
  TempDir dir;
  WritePair(dir.path(), 17, 96, 64);
  const std::string chain = " left.png right.png -p 'census > sgm > wta(right=true)' --max-disp 16";
  const RunResult fused = RunStereo("bench" + chain + " --runs 1 --json --no-baseline", dir.path());
  ASSERT_EQ(fused.exit_code, 0) << fused.output;
  const bool ran_fused = fused.out.find("\"fused\": true") != std::string::npos;
  if (ran_fused) {
    EXPECT_NE(fused.out.find("\"census>sgm>wta\": "), std::string::npos) << fused.out;
    EXPECT_NE(fused.out.find("\"staged\": {\"median_ms\": "), std::string::npos) << fused.out;
    EXPECT_NE(fused.out.find("\"dram\": {\"fused_bytes\": "), std::string::npos) << fused.out;
  } else {
    EXPECT_NE(fused.out.find("\"fused\": false"), std::string::npos) << fused.out;  // CPU without AVX2
  }
  // --no-staged keeps fusion and drops only the staged comparison.
  const RunResult fused_only = RunStereo("bench" + chain + " --runs 1 --json --no-baseline --no-staged", dir.path());
  ASSERT_EQ(fused_only.exit_code, 0) << fused_only.output;
  EXPECT_EQ(fused_only.out.find("\"staged\": {"), std::string::npos) << fused_only.out;
  EXPECT_EQ(fused_only.out.find("\"fused\": true") != std::string::npos, ran_fused) << fused_only.out;
  const RunResult staged = RunStereo("bench" + chain + " --runs 1 --json --no-baseline --no-fuse", dir.path());
  ASSERT_EQ(staged.exit_code, 0) << staged.output;
  EXPECT_NE(staged.out.find("\"fused\": false"), std::string::npos) << staged.out;
  EXPECT_NE(staged.out.find("\"stages\": {\"census\": "), std::string::npos) << staged.out;

  const RunResult m1 = RunStereo("match" + chain + " -o f.pfm", dir.path());
  const RunResult m2 = RunStereo("match" + chain + " -o s.pfm --no-fuse", dir.path());
  ASSERT_EQ(m1.exit_code, 0) << m1.output;
  ASSERT_EQ(m2.exit_code, 0) << m2.output;
  EXPECT_EQ(m1.out.find("(fused)") != std::string::npos, ran_fused) << m1.out;
  EXPECT_EQ(m2.out.find("(fused)"), std::string::npos) << m2.out;
  const DisparityMap a = io::ReadDisparity(dir / "f.pfm");
  const DisparityMap b = io::ReadDisparity(dir / "s.pfm");
  ASSERT_EQ(a.values.size(), b.values.size());
  int differ = 0, valid = 0;
  for (int y = 0; y < a.values.rows; ++y) {
    for (int x = 0; x < a.values.cols; ++x) {
      const float u = a.at(y, x), v = b.at(y, x);
      valid += DisparityMap::IsValid(v);
      differ += DisparityMap::IsValid(u) != DisparityMap::IsValid(v) || (DisparityMap::IsValid(v) && u != v);
    }
  }
  EXPECT_EQ(differ, 0) << "fused and staged outputs differ";
  EXPECT_GT(valid, a.values.rows * a.values.cols / 2);
}

// Middlebury-style figures computed here from the estimate `stereo match` writes with the same
// pipeline: bad2.0_all (error > 2 or no estimate), avgerr over valid estimates (clipped to
// [0, ndisp]), invalid.
struct Expected {
  double bad2_all = 0, avgerr = 0, invalid = 0;
};
Expected Score(const DisparityMap& estimate, const DisparityMap& gt, float ndisp) {
  size_t total = 0, bad = 0, valid = 0;
  double sum = 0;
  for (int y = 0; y < gt.height(); ++y) {
    for (int x = 0; x < gt.width(); ++x) {
      ++total;
      float d = estimate.at(y, x);
      if (!DisparityMap::IsValid(d)) { ++bad; continue; }
      d = std::min(std::max(d, 0.0f), ndisp);
      const float e = std::fabs(d - gt.at(y, x));
      ++valid;
      sum += e;
      if (e > 2.0f) ++bad;
    }
  }
  return {100.0 * bad / total, sum / valid, 100.0 * (total - valid) / total};
}

// The cells of the markdown row that starts with "| <pipeline> | <scene> |".
std::vector<std::string> RowCells(const std::string& table, const std::string& start) {
  const size_t at = table.find(start);
  if (at == std::string::npos) return {};
  const std::string line = table.substr(at, table.find('\n', at) - at);
  std::vector<std::string> cells;
  std::stringstream in(line);
  std::string cell;
  while (std::getline(in, cell, '|')) {
    const size_t b = cell.find_first_not_of(' '), e = cell.find_last_not_of(' ');
    if (b != std::string::npos) cells.push_back(cell.substr(b, e - b + 1));
  }
  return cells;
}

// The markdown tables without their time_s column (the last one), which differs between runs.
std::string WithoutTimes(const std::string& table) {
  std::stringstream in(table);
  std::string line, out;
  while (std::getline(in, line)) {
    if (!line.empty() && line[0] == '|') {
      const size_t last = line.find_last_of('|', line.size() - 2);
      line = line.substr(0, last + 1);
    }
    out += line + "\n";
  }
  return out;
}

TEST(StereoEval, TableMatchesMetricsComputedFromTheMatchOutput) {
  TempDir dir;
  const datasets::SyntheticPair pair = WriteMiddlebury2014Scene(dir / "data", 21, 24);
  const RunResult r = RunStereo("eval --data data -p sad --threads 1", dir.path());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.out.find("### middlebury2014: per scene"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("| pipeline | scene | bad2.0_noc | bad2.0_all | avgerr | rms | invalid | time_s |"),
            std::string::npos) << r.out;
  EXPECT_NE(r.err.find("[1/1] sad middlebury2014/data"), std::string::npos) << r.err;

  const std::string scene = "middlebury2014/data";
  const std::vector<std::string> cells = RowCells(r.out, "| sad | " + scene + " |");
  ASSERT_EQ(cells.size(), 8u) << r.out;
  ASSERT_EQ(RunStereo("match data/im0.png data/im1.png -p sad --max-disp 24 -o d.pfm --threads 1", dir.path()).exit_code, 0);
  const Expected expected = Score(io::ReadDisparity(dir / "d.pfm"), pair.ground_truth, 24.0f);
  EXPECT_NEAR(std::stod(cells[3]), expected.bad2_all, 0.0005);
  EXPECT_NEAR(std::stod(cells[4]), expected.avgerr, 0.0005);
  EXPECT_NEAR(std::stod(cells[6]), expected.invalid, 0.0005);
  EXPECT_LT(expected.bad2_all, 20.0);  // the pipeline really matched

  const RunResult csv = RunStereo("eval --data data -p sad --csv", dir.path());
  ASSERT_EQ(csv.exit_code, 0);
  EXPECT_EQ(csv.out.rfind("table,dataset,pipeline,scene,metric,value\n", 0), 0u);
  EXPECT_NE(csv.out.find("scene,middlebury2014,sad,middlebury2014/data,bad2.0_all,"), std::string::npos) << csv.out;
  EXPECT_NE(csv.out.find("summary,middlebury2014,sad,,scenes,1"), std::string::npos) << csv.out;
  const RunResult json = RunStereo("eval --data data -p sad --json", dir.path());
  EXPECT_NE(json.out.find("\"summary\": ["), std::string::npos) << json.out;
}

TEST(StereoEval, ShardsMergeIntoTheSameTableAsOneRunAndResumeSkipsDoneScenes) {
  TempDir dir;
  for (int i = 0; i < 3; ++i) WriteMiddlebury2014Scene(dir / ("s" + std::to_string(i)), 30 + i, 24);
  // Three scenes in one tree, two pipelines; one spec has commas inside parentheses.
  const std::string data = "--data " + dir.path();
  const std::string specs = " -p 'sad,ad > box(r=2,) > wta'";
  RunResult bad_spec = RunStereo("eval " + data + specs, dir.path());
  EXPECT_EQ(bad_spec.exit_code, 1);  // "box(r=2,)" is a syntax error
  const std::string good = " -p 'sad,ad > box(r=1) > wta'";
  const RunResult one = RunStereo("eval " + data + good, dir.path());
  ASSERT_EQ(one.exit_code, 0) << one.output;
  const RunResult a = RunStereo("eval " + data + good + " --shard 0/2 --results a.json", dir.path());
  const RunResult b = RunStereo("eval " + data + good + " --shard 1/2 --results b.json", dir.path());
  ASSERT_EQ(a.exit_code, 0) << a.output;
  ASSERT_EQ(b.exit_code, 0) << b.output;
  EXPECT_NE(a.err.find("[4/4]"), std::string::npos) << a.err;  // scenes 0 and 2, two pipelines
  EXPECT_NE(b.err.find("[2/2]"), std::string::npos) << b.err;  // scene 1
  const RunResult merged = RunStereo("eval --merge a.json,b.json", dir.path());
  ASSERT_EQ(merged.exit_code, 0) << merged.output;
  EXPECT_EQ(WithoutTimes(merged.out), WithoutTimes(one.out));
  EXPECT_NE(one.out.find("| ad > box(r=1) > wta | 3 |"), std::string::npos) << one.out;

  // Resume: a second run with the same results file runs nothing and prints the same table.
  const RunResult again = RunStereo("eval " + data + good + " --shard 0/2 --results a.json", dir.path());
  ASSERT_EQ(again.exit_code, 0) << again.output;
  EXPECT_EQ(again.err.find("[1/"), std::string::npos) << again.err;
  EXPECT_EQ(again.out, a.out);
}

TEST(StereoEval, EmptyOrMissingDataFolderIsAnError) {
  TempDir dir;
  RunResult r = RunStereo("eval --data . -p sad", dir.path());
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("error: "), std::string::npos);
  r = RunStereo("eval --data nothere -p sad", dir.path());
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("nothere"), std::string::npos) << r.err;
  r = RunStereo("eval -p sad", dir.path());
  EXPECT_EQ(r.exit_code, 2);
  r = RunStereo("eval --data . --shard 2/2", dir.path());
  EXPECT_EQ(r.exit_code, 2);
  WriteText(dir / "junk.json", "{\"x\": 1}");
  r = RunStereo("eval --merge junk.json", dir.path());
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("junk.json"), std::string::npos) << r.err;
}

TEST(StereoEval, OutWritesMiddleburySubmissionFiles) {
  TempDir dir;
  std::system(("mkdir -p '" + dir.path() + "/data'").c_str());
  WriteMiddlebury2014Scene(dir / "data/train", 40, 24);
  // A test-split scene: no GT, so it is run and saved but not scored.
  WriteMiddlebury2014Scene(dir / "data/test", 41, 24);
  std::remove((dir / "data/test/disp0GT.pfm").c_str());
  std::remove((dir / "data/test/mask0nocc.png").c_str());
  const RunResult r = RunStereo("eval --data data -p sad --out sub", dir.path());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  for (const char* scene : {"train", "test"}) {
    const std::string folder = dir / ("sub/sad/" + std::string(scene));
    const DisparityMap d = io::ReadDisparity(folder + "/disp0sad.pfm");
    EXPECT_EQ(d.width(), 131);
    EXPECT_GE(std::stod(ReadText(folder + "/timesad.txt")), 0.0);
  }
  const std::vector<std::string> test_row = RowCells(r.out, "| sad | middlebury2014/test |");
  ASSERT_EQ(test_row.size(), 8u) << r.out;
  EXPECT_EQ(test_row[2], "-");
  EXPECT_EQ(test_row[3], "-");
  // The summary averages only the scored scene.
  const std::vector<std::string> train_row = RowCells(r.out, "| sad | middlebury2014/train |");
  const std::vector<std::string> summary = RowCells(r.out, "| sad | 2 |");
  ASSERT_EQ(summary.size(), 8u) << r.out;
  EXPECT_EQ(summary[3], train_row[3]);
}

}  // namespace
}  // namespace stereo::cli_test
