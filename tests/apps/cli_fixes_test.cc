// The CLI fixes of issue 16 (a new user's trial): stale resume, one --threads rule, repeated
// flags, overwrites, help texts that match behaviour, friendlier defaults. Each test failed
// before its fix.
#include <algorithm>
#include <cstdio>
#include <cmath>
#include <sstream>
#include <thread>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include "cli_test_util.h"
#include "stereo/core/io.h"
#include "stereo/core/registry.h"
#include "stereo/core/spec.h"
#include "stereo/stages/builtin.h"

namespace stereo::cli_test {
namespace {

bool Has(const std::string& text, const std::string& part) { return text.find(part) != std::string::npos; }

// The cells of the first markdown row starting with `prefix`.
std::vector<std::string> Row(const std::string& table, const std::string& prefix) {
  const size_t start = table.find(prefix);
  if (start == std::string::npos) return {};
  const std::string line = table.substr(start, table.find('\n', start) - start);
  std::vector<std::string> cells;
  std::stringstream in(line);
  std::string cell;
  while (std::getline(in, cell, '|')) {
    cell.erase(0, cell.find_first_not_of(' '));
    cell.erase(cell.find_last_not_of(' ') + 1);
    if (!cell.empty()) cells.push_back(cell);
  }
  return cells;
}

TEST(CliFixes, ResumeRerunsResultsWhoseSpecFileChanged) {
  TempDir dir;
  WriteMiddlebury2014Scene(dir / "data", 41, 24);
  WriteText(dir / "p.yaml", "stages:\n  - ad\n  - wta\n");
  const RunResult first = RunStereo("eval --data data -p p.yaml --results r.json --threads 1", dir.path());
  ASSERT_EQ(first.exit_code, 0) << first.output;
  // Same label (the file name), other content.
  WriteText(dir / "p.yaml", "stages:\n  - census\n  - sgm\n  - wta\n");
  const RunResult resumed = RunStereo("eval --data data -p p.yaml --results r.json --threads 1", dir.path());
  ASSERT_EQ(resumed.exit_code, 0) << resumed.output;
  EXPECT_TRUE(Has(resumed.err, "note: 1 result(s) in 'r.json' were made with another spec")) << resumed.err;
  const RunResult fresh = RunStereo("eval --data data -p p.yaml --threads 1", dir.path());
  const std::vector<std::string> a = Row(first.out, "| p | middlebury2014/data |");
  const std::vector<std::string> b = Row(resumed.out, "| p | middlebury2014/data |");
  const std::vector<std::string> c = Row(fresh.out, "| p | middlebury2014/data |");
  ASSERT_GE(a.size(), 4u) << first.out;
  ASSERT_GE(b.size(), 4u) << resumed.out;
  ASSERT_GE(c.size(), 4u) << fresh.out;
  EXPECT_NE(a[3], b[3]) << "stale figures were reused";
  EXPECT_EQ(b[3], c[3]);
  // A run with the same spec and range reuses the result; another range does not.
  const RunResult same = RunStereo("eval --data data -p p.yaml --results r.json", dir.path());
  EXPECT_FALSE(Has(same.err, "[1/1]")) << same.err;
  const RunResult range = RunStereo("eval --data data -p p.yaml --results r.json --max-disp 16", dir.path());
  EXPECT_TRUE(Has(range.err, "[1/1]")) << range.err;
}

TEST(CliFixes, OneThreadsRuleForEveryCommand) {
  TempDir dir;
  WritePair(dir.path(), 3);
  WriteMiddlebury2014Scene(dir / "data", 42, 24);
  for (const std::string& command :
       {std::string("match left.png right.png -p sad --max-disp 16"), std::string("eval --data data -p sad"),
        std::string("bench left.png right.png -p sad --max-disp 16 --runs 1 --no-baseline")}) {
    for (const char* bad : {"0", "-2"}) {
      const RunResult r = RunStereo(command + " --threads " + bad, dir.path());
      EXPECT_EQ(r.exit_code, 2) << command << " --threads " << bad << "\n" << r.output;
      EXPECT_TRUE(Has(r.err, "--threads: expected -1 (all cores) or a count from 1")) << r.err;
    }
  }
  const int cores = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  const RunResult quiet = RunStereo("match left.png right.png -p sad --max-disp 16 --threads 999 --quiet", dir.path());
  EXPECT_EQ(quiet.exit_code, 0) << quiet.output;
  EXPECT_EQ(quiet.output, "");  // no TBB warning through --quiet
  const RunResult loud = RunStereo("match left.png right.png -p sad --max-disp 16 --threads 999", dir.path());
  EXPECT_EQ(loud.exit_code, 0) << loud.output;
  EXPECT_TRUE(Has(loud.err, "note: --threads 999 is more than the")) << loud.err;
  EXPECT_TRUE(Has(loud.out, "; " + std::to_string(cores) + " thread(s)")) << loud.out;
  EXPECT_FALSE(Has(loud.output, "TBB")) << loud.output;
}

TEST(CliFixes, RepeatedFlagsAreRefused) {
  TempDir dir;
  WritePair(dir.path(), 4);
  RunResult r = RunStereo("match left.png right.png -p sad -p sgm --max-disp 16", dir.path());
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_TRUE(Has(r.err, "--pipeline given twice ('sad', then 'sgm')")) << r.err;
  r = RunStereo("eval --data a --data b", dir.path());
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_TRUE(Has(r.err, "--data given twice ('a', then 'b'); give it once with a comma-separated list, e.g. --data a,b"))
      << r.err;
  r = RunStereo("match left.png right.png --max-disp 16 --max-disp=24", dir.path());
  EXPECT_EQ(r.exit_code, 2) << r.output;
}

// bench-nn reads its flags with the shared parser: unknown, repeated and malformed flags are
// command-line mistakes (exit 2) like everywhere else, and --help lists every flag with its default.
TEST(CliFixes, BenchNnUsesTheSharedFlagParser) {
  TempDir dir;
  RunResult r = RunStereo("bench-nn --help", dir.path());
  if (Has(r.output, "bench-nn is not available")) GTEST_SKIP() << "no stereo::nn_bench in this build";
  EXPECT_EQ(r.exit_code, 0) << r.output;
  for (const char* flag : {"--json", "--quick", "--memory", "--runs", "--threads", "--only"}) {
    EXPECT_TRUE(Has(r.out, flag)) << flag << "\n" << r.out;
  }
  EXPECT_TRUE(Has(r.out, "usage: stereo bench-nn [--json] [--quick]")) << r.out;
  EXPECT_TRUE(Has(r.out, "(default: 3)")) << r.out;
  EXPECT_TRUE(Has(r.out, "backward rule alone")) << r.out;
  for (const char* bad : {"bench-nn --bogus", "bench-nn --runs 0", "bench-nn --threads x",
                          "bench-nn --runs 1 --runs 2", "bench-nn --only a --only b"}) {
    r = RunStereo(bad, dir.path());
    EXPECT_EQ(r.exit_code, 2) << bad << ": " << r.output;
    EXPECT_TRUE(Has(r.err, "error: ")) << bad << ": " << r.err;
  }
  r = RunStereo("bench-nn --runs 1 --runs 2", dir.path());
  EXPECT_TRUE(Has(r.err, "--runs given twice")) << r.err;
  r = RunStereo("bench-nn --quick --runs 1 --threads 1 --only no_such_op", dir.path());
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_TRUE(Has(r.err, "--only 'no_such_op' names no op")) << r.err;
}

TEST(CliFixes, OutputsMayNotOverwriteInputsOrEachOther) {
  TempDir dir;
  WritePair(dir.path(), 5);
  const std::string before = ReadText(dir / "left.png");
  RunResult r = RunStereo("match left.png right.png -p sad --max-disp 16 -o ./left.png", dir.path());
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_TRUE(Has(r.err, "-o './left.png' is the LEFT input")) << r.err;
  EXPECT_TRUE(ReadText(dir / "left.png") == before);
  r = RunStereo("match left.png right.png -p sad --max-disp 16 -o x.png --color x.png", dir.path());
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_TRUE(Has(r.err, "-o and --color both name 'x.png'")) << r.err;
  EXPECT_FALSE(Exists(dir / "x.png"));
  ASSERT_EQ(RunStereo("match left.png right.png -p sad --max-disp 16 -o d.pfm", dir.path()).exit_code, 0);
  r = RunStereo("viz d.pfm -o d.png --error-map d.png --gt d.pfm", dir.path());
  EXPECT_EQ(r.exit_code, 2) << r.output;
}

TEST(CliFixes, HelpAndDocsMatchBehaviour) {
  TempDir dir;
  WritePair(dir.path(), 6);
  RunResult r = RunStereo("help match", dir.path());
  EXPECT_EQ(r.exit_code, 0);
  EXPECT_EQ(r.out.rfind("usage: stereo match LEFT RIGHT", 0), 0u) << r.out;
  r = RunStereo("--version", dir.path());
  EXPECT_EQ(r.exit_code, 0);
  EXPECT_EQ(r.out.rfind("stereo 0.", 0), 0u) << r.out;
  r = RunStereo("eval --help", dir.path());
  EXPECT_TRUE(Has(r.out, "KITTI 2012 kitti2012/disp_0/<frame>.png")) << r.out;
  EXPECT_TRUE(Has(r.out, "SceneFlow sceneflow/<scene>.pfm")) << r.out;
  r = RunStereo("bench --help", dir.path());
  EXPECT_EQ(r.out.rfind("usage: stereo bench LEFT RIGHT [-p SPEC] [flags]", 0), 0u) << r.out;
  // The top-level help points at `bench-nn --model --help`: a help request is never a flag's value.
  r = RunStereo("bench-nn --model --help", dir.path());
  EXPECT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(r.out.rfind("usage: stereo bench-nn --model SPEC", 0), 0u) << r.out;
  r = RunStereo("match left.png right.png --max-disp 16 --tile-overlap 4", dir.path());
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_TRUE(Has(r.err, "--tile-overlap applies only with --tile")) << r.err;
  r = RunStereo("match left.png right.png --max-disp 16 -p ''", dir.path());
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_TRUE(Has(r.err, "-p: empty pipeline")) << r.err;
  // A bad results file names itself, not OpenCV's storage formats.
  WriteText(dir / "bad.json", "results: [1, 2]\n");
  r = RunStereo("eval --merge bad.json", dir.path());
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_TRUE(Has(r.err, "'bad.json' is not a stereo eval results file")) << r.err;
  EXPECT_FALSE(Has(r.err, "Unsupported file storage format")) << r.err;
  WriteText(dir / "broken.json", "{\"format\": ");
  r = RunStereo("eval --merge broken.json", dir.path());
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_FALSE(Has(r.err, "Unsupported file storage format")) << r.err;
  EXPECT_TRUE(Has(r.err, "broken.json")) << r.err;
}

TEST(CliFixes, StagesListingKeepsColumnsAligned) {
  TempDir dir;
  const RunResult r = RunStereo("stages", dir.path());
  ASSERT_EQ(r.exit_code, 0);
  std::stringstream in(r.out);
  std::string line;
  size_t column = std::string::npos;
  int rows = 0;
  while (std::getline(in, line)) {
    if (line.rfind("    ", 0) != 0) continue;
    const size_t at = line.find(" default ");
    ASSERT_NE(at, std::string::npos) << line;
    if (column == std::string::npos) column = at;
    EXPECT_EQ(at, column) << line;
    ++rows;
  }
  EXPECT_GT(rows, 20);
}

TEST(CliFixes, ReadmePresetTableMatchesTheRegistry) {
  const std::string readme = ReadText(std::string(STEREO_SOURCE_DIR) + "/README.md");
  ASSERT_FALSE(readme.empty());
  RegisterBuiltinStages();
  for (const char* name : {"sgm", "adcensus", "sad"}) {
    const Preset* preset = PresetRegistry::Global().Find(name);
    ASSERT_NE(preset, nullptr);
    const std::string canonical = ParsePipelineSpec(preset->spec).ToString();
    EXPECT_TRUE(Has(readme, "| `" + canonical + "` |")) << name << ": README should show `" << canonical << "`";
  }
}

TEST(CliFixes, DefaultRangeFollowsTheImageWidth) {
  TempDir dir;
  WritePair(dir.path(), 8, 1242, 24);  // KITTI's width: 1242 / 8 = 155.25 -> 160
  RunResult r = RunStereo("match left.png right.png -p sad -o d.png", dir.path());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_TRUE(Has(r.err, "searching [0, 160) for the 1242 px wide image")) << r.err;
  EXPECT_TRUE(Has(r.out, "disparity range [0, 160)")) << r.out;
  // A minimum above the derived bound keeps 16 levels; flags and spec ranges win, without a note.
  r = RunStereo("match left.png right.png -p sad --min-disp 200 -o e.pfm", dir.path());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_TRUE(Has(r.out, "disparity range [200, 216)")) << r.out;
  r = RunStereo("match left.png right.png -p sad --max-disp 32 -o f.pfm", dir.path());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_TRUE(Has(r.out, "disparity range [0, 32)")) << r.out;
  EXPECT_FALSE(Has(r.err, "--max-disp given")) << r.err;
  WriteText(dir / "p.yaml", "stages:\n  - ad\n  - box: {r: 2}\n  - wta\nmax_disp: 22\n");
  r = RunStereo("match left.png right.png -p p.yaml -o g.pfm", dir.path());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_TRUE(Has(r.out, "disparity range [0, 22)")) << r.out;
  EXPECT_FALSE(Has(r.err, "--max-disp given")) << r.err;
  // Wide and narrow images: the cap (a KITTI PNG holds < 256) and the floor.
  WritePair(dir.path(), 3, 2500, 20);
  r = RunStereo("match left.png right.png -p sad -o h.png", dir.path());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_TRUE(Has(r.out, "disparity range [0, 256)")) << r.out;
  WritePair(dir.path(), 3, 61, 20);
  r = RunStereo("match left.png right.png -p sad -o i.pfm", dir.path());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_TRUE(Has(r.out, "disparity range [0, 16)")) << r.out;
}

TEST(CliFixes, FriendlierDefaults) {
  TempDir dir;
  WritePair(dir.path(), 8, 301, 41);
  RunResult r = RunStereo("match left.png right.png -p sad", dir.path());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_TRUE(Has(r.out, "wrote     nothing (no -o or --color given)")) << r.out;
  // No --max-disp: the bound comes from the width (301 / 8 = 37 -> 48), with a note.
  EXPECT_TRUE(Has(r.err, "note: no --max-disp given: searching [0, 48) for the 301 px wide image")) << r.err;
  EXPECT_TRUE(Has(r.out, "disparity range [0, 48)")) << r.out;
  EXPECT_EQ(r.err.find('\r'), std::string::npos) << "no progress bar when piped";
  // A gray left image with a colour right one is matched in gray.
  const cv::Mat colour = io::ReadImageRaw(dir / "right.png");
  ASSERT_EQ(colour.channels(), 1);
  cv::Mat bgr;
  cv::merge(std::vector<cv::Mat>{colour, colour, colour}, bgr);
  cv::imwrite(dir / "right_bgr.png", bgr);
  r = RunStereo("match left.png right_bgr.png -p sad --max-disp 16 -o a.pfm", dir.path());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_TRUE(Has(r.err, "note: LEFT is gray and RIGHT is colour; matching both in gray")) << r.err;
  ASSERT_EQ(RunStereo("match left.png right.png -p sad --max-disp 16 -o b.pfm", dir.path()).exit_code, 0);
  // Same result as the gray pair, up to float rounding of the colour-to-gray weights.
  const DisparityMap a = io::ReadDisparity(dir / "a.pfm"), b = io::ReadDisparity(dir / "b.pfm");
  int differ = 0;
  for (int y = 0; y < a.height(); ++y) {
    for (int x = 0; x < a.width(); ++x) {
      const float u = a.at(y, x), v = b.at(y, x);
      differ += (DisparityMap::IsValid(u) != DisparityMap::IsValid(v)) ||
                (DisparityMap::IsValid(u) && std::fabs(u - v) > 0.5f);
    }
  }
  EXPECT_LT(differ, a.width() * a.height() / 100);
}

// Runs `stereo <arguments>` on a pseudo-terminal (util-linux `script`); returns what it printed.
std::string RunOnTerminal(const std::string& arguments, const std::string& dir) {
  const std::string command = "cd '" + dir + "' && script -qec \"'" STEREO_CLI_PATH "' " + arguments +
                              "\" /dev/null 2>&1";
  FILE* pipe = popen(command.c_str(), "r");
  if (pipe == nullptr) return "";
  std::string out;
  char buffer[4096];
  size_t n = 0;
  while ((n = fread(buffer, 1, sizeof(buffer), pipe)) > 0) out.append(buffer, n);
  pclose(pipe);
  return out;
}

TEST(CliFixes, MatchDrawsAProgressBarOnATerminalOnly) {
  if (!Exists("/usr/bin/script")) GTEST_SKIP() << "util-linux `script` is not installed";
  TempDir dir;
  WritePair(dir.path(), 9);
  const std::string shown = RunOnTerminal("match left.png right.png -p sad --max-disp 16", dir.path());
  EXPECT_TRUE(Has(shown, "match [##############################] 100%")) << shown;
  EXPECT_TRUE(Has(shown, "pipeline  ad > box")) << shown;
  const std::string quiet = RunOnTerminal("match left.png right.png -p sad --max-disp 16 --quiet", dir.path());
  EXPECT_FALSE(Has(quiet, "%")) << quiet;
  // Piped (RunStereo): no bar either.
  const RunResult piped = RunStereo("match left.png right.png -p sad --max-disp 16", dir.path());
  EXPECT_FALSE(Has(piped.err, "100%")) << piped.err;
}

TEST(CliFixes, PngColourProfilesRaiseNoLibpngWarnings) {
  // The bundled tsukuba all.png carries an iCCP chunk that libpng warns about.
  TempDir dir;
  const std::string sample = std::string(STEREO_SOURCE_DIR) + "/datasets/sample/tsukuba";
  ASSERT_TRUE(ReadText(sample + "/all.png").find("iCCP") != std::string::npos);
  const RunResult r = RunStereo("eval --data '" + sample + "' -p sad", dir.path());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_FALSE(Has(r.err, "libpng")) << r.err;
  EXPECT_TRUE(Has(r.out, "| sad | middlebury2001/tsukuba |")) << r.out;
}

TEST(CliFixes, VizTakesItsColourRangeFromTheGroundTruthOrAPercentile) {
  TempDir dir;
  DisparityMap gt(40, 20), estimate(40, 20);
  for (int y = 0; y < 20; ++y) {
    for (int x = 0; x < 40; ++x) {
      gt.at(y, x) = 2.0f + 0.25f * x;
      estimate.at(y, x) = gt.at(y, x);
    }
  }
  estimate.at(3, 3) = 900.0f;  // one outlier would wash out a min..max map
  io::WriteDisparity(dir / "gt.pfm", gt);
  io::WriteDisparity(dir / "d.pfm", estimate);
  ASSERT_EQ(RunStereo("viz d.pfm --gt gt.pfm --range gt -o a.png", dir.path()).exit_code, 0);
  ASSERT_EQ(RunStereo("viz d.pfm --min 2 --max 11.75 -o b.png", dir.path()).exit_code, 0);
  EXPECT_TRUE(ReadText(dir / "a.png") == ReadText(dir / "b.png"));
  ASSERT_EQ(RunStereo("viz d.pfm --range map -o c.png", dir.path()).exit_code, 0);
  EXPECT_TRUE(ReadText(dir / "a.png") != ReadText(dir / "c.png"));
  ASSERT_EQ(RunStereo("viz d.pfm --range p1 -o p.png", dir.path()).exit_code, 0);
  EXPECT_TRUE(ReadText(dir / "p.png") != ReadText(dir / "c.png"));
  RunResult r = RunStereo("viz d.pfm --range gt -o e.png", dir.path());
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_TRUE(Has(r.err, "--range gt needs --gt")) << r.err;
  r = RunStereo("viz d.pfm --range p60 -o e.png", dir.path());
  EXPECT_EQ(r.exit_code, 2);
  // An 8-bit PNG ground truth (Middlebury 2001-2006) without its scale: the error names the flag.
  cv::Mat gt8(20, 40, CV_8UC1, cv::Scalar(40));
  cv::imwrite(dir / "gt8.png", gt8);
  r = RunStereo("viz d.pfm --gt gt8.png -o f.png", dir.path());
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_TRUE(Has(r.err, "is an 8-bit disparity image")) << r.err;
  EXPECT_TRUE(Has(r.err, "give it with --png-scale S")) << r.err;
  EXPECT_FALSE(Exists(dir / "f.png"));
  r = RunStereo("viz d.pfm --gt gt8.png --png-scale 4 -o f.png", dir.path());
  EXPECT_EQ(r.exit_code, 0) << r.err;
  EXPECT_TRUE(Has(r.out, "EPE")) << r.out;
}

}  // namespace
}  // namespace stereo::cli_test
