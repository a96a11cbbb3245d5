// Bad input through the built `stereo` binary: every row must fail with a non-zero exit status,
// a message naming the file/flag/token at fault, no crash (no signal), and no file left behind
// (not even a temporary). Stage options are covered exhaustively: every option of every
// registered stage gets a value of the wrong type.
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <limits>
#include <fstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "run_cli.h"
#include "stereo/core/io.h"
#include "stereo/core/registry.h"
#include "stereo/core/spec.h"
#include "stereo/datasets/synthetic.h"
#include "stereo/stages/builtin.h"

namespace stereo {
namespace {

using reliability::CliResult;
using reliability::ListTree;
using reliability::RunCli;
using reliability::ScratchDir;

void WriteBytes(const std::string& path, const std::string& bytes) {
  std::ofstream(path, std::ios::binary) << bytes;
}

std::string ReadBytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

std::string BigEndian32(uint32_t v) {
  return std::string{static_cast<char>(v >> 24), static_cast<char>(v >> 16), static_cast<char>(v >> 8),
                     static_cast<char>(v)};
}

// PNG's CRC-32 (reflected polynomial 0xEDB88320), bit by bit: slow but obviously right.
uint32_t Crc32(const std::string& bytes) {
  uint32_t crc = 0xFFFFFFFFu;
  for (unsigned char c : bytes) {
    crc ^= c;
    for (int k = 0; k < 8; ++k) crc = (crc >> 1) ^ (0xEDB88320u & (0u - (crc & 1u)));
  }
  return ~crc;
}

std::string PngChunk(const std::string& type, const std::string& data) {
  const std::string body = type + data;
  const uint32_t crc = Crc32(body);
  return BigEndian32(static_cast<uint32_t>(data.size())) + body + BigEndian32(crc);
}

// A PNG with a valid header claiming 100000 x 100000 gray pixels and almost no data.
std::string HugePng() {
  std::string ihdr = BigEndian32(100000) + BigEndian32(100000) + std::string("\x08\x00\x00\x00\x00", 5);
  return std::string("\x89PNG\r\n\x1a\n", 8) + PngChunk("IHDR", ihdr) + PngChunk("IDAT", std::string(16, '\0')) +
         PngChunk("IEND", "");
}

// The shared fixture: a valid pair and a zoo of broken files, written once.
class BadInput : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new ScratchDir();
    const ScratchDir& d = *dir_;
    datasets::SyntheticOptions options;
    options.width = 96;
    options.height = 64;
    options.seed = 3;
    options.max_disparity = 12.0f;
    const auto pair = datasets::MakeSyntheticPair(options);
    io::WriteImage(d / "left.png", pair.left.ToU8());
    io::WriteImage(d / "right.png", pair.right.ToU8());
    io::WriteImage(d / "right80.png", pair.right.ToU8().colRange(0, 80).clone());
    io::WriteImage(d / "one.png", pair.left.ToU8()(cv::Rect(0, 0, 1, 1)).clone());
    io::WriteImage(d / "narrow.png", pair.left.ToU8().colRange(0, 40).clone());
    io::WriteDisparity(d / "gt.pfm", pair.ground_truth);
    const std::string png = ReadBytes(d / "left.png");
    WriteBytes(d / "trunc.png", png.substr(0, png.size() / 3));
    std::string garbage;
    uint32_t state = 12345;
    for (int i = 0; i < 600; ++i) garbage += static_cast<char>((state = state * 1103515245u + 12345u) >> 24);
    WriteBytes(d / "garbage.png", garbage);
    WriteBytes(d / "huge.png", HugePng());
    const std::string pfm = ReadBytes(d / "gt.pfm");
    WriteBytes(d / "trunc.pfm", pfm.substr(0, pfm.size() / 2));
    WriteBytes(d / "garbage.pfm", "Pf\nxx yy\n-1\n" + garbage);
    WriteBytes(d / "huge.pfm", "Pf\n1000000 1000000\n-1\n" + std::string(64, '\0'));
    // Float images with NaN / INF pixels (ReadImage accepts float PFM and TIFF).
    cv::Mat with_nan;
    pair.left.pixels.copyTo(with_nan);
    with_nan.at<float>(5, 7) = std::numeric_limits<float>::quiet_NaN();
    io::WritePfm(d / "nan.pfm", with_nan);
    with_nan.at<float>(5, 7) = std::numeric_limits<float>::infinity();
    io::WriteImage(d / "inf.tiff", with_nan);
    WriteBytes(d / "not_weights.safetensors", "this is not a weights file at all\n");
    // Claims a 1 GB header in a tiny file.
    WriteBytes(d / "short_header.safetensors", std::string("\x00\x00\x00\x40\x00\x00\x00\x00{", 9));
    WriteBytes(d / "bad.yaml", "stages: [census, {sgm: \n");
    WriteBytes(d / "wrong_schema.json", "{\"stages\": 42}");
    std::filesystem::create_directories(d / "empty_dataset");
    std::filesystem::create_directories(d / "dir.pfm");
    // Middlebury-2014 scenes whose ground truth is truncated / claims a huge size.
    const std::pair<const char*, std::string> bad_gts[] = {
        {"scene_badgt", pfm.substr(0, pfm.size() / 2)},
        {"scene_hugegt", "Pf\n1000000 1000000\n-1\n" + std::string(64, '\0')}};
    for (const auto& [name, gt] : bad_gts) {
      const std::string scene = d / (std::string(name) + "/Scene");
      std::filesystem::create_directories(scene);
      io::WriteImage(scene + "/im0.png", pair.left.ToU8());
      io::WriteImage(scene + "/im1.png", pair.right.ToU8());
      WriteBytes(scene + "/disp0GT.pfm", gt);
      WriteBytes(scene + "/calib.txt",
                 "cam0=[100 0 48; 0 100 32; 0 0 1]\ncam1=[100 0 48; 0 100 32; 0 0 1]\ndoffs=0\nbaseline=100\n"
                 "width=96\nheight=64\nndisp=16\nisint=0\nvmin=1\nvmax=15\n");
    }
  }
  static void TearDownTestSuite() {
    delete dir_;
    dir_ = nullptr;
  }

  // Runs the CLI and checks the four properties of a clean failure.
  static void ExpectCleanFailure(const std::vector<std::string>& args, const std::string& needle) {
    std::string joined;
    for (const auto& a : args) joined += " '" + a + "'";
    SCOPED_TRACE("stereo" + joined);
    const std::vector<std::string> before = ListTree(dir_->path());
    const CliResult r = RunCli(args, dir_->path());
    EXPECT_FALSE(r.signaled) << "crashed with signal " << r.signal << "\n" << r.err;
    EXPECT_NE(r.exit_code, 0) << r.out << r.err;
    EXPECT_TRUE(r.exit_code == 1 || r.exit_code == 2) << "exit " << r.exit_code;
    EXPECT_NE(r.err.find(needle), std::string::npos) << "expected '" << needle << "' in:\n" << r.err;
    EXPECT_EQ(ListTree(dir_->path()), before) << "the failed run left files behind";
    // STEREO_RELIABILITY_VERBOSE=1 prints every message, to review their wording.
    if (std::getenv("STEREO_RELIABILITY_VERBOSE") != nullptr) std::printf("$%s\n  [%d] %s", joined.c_str(), r.exit_code, r.err.c_str());
  }

  static ScratchDir* dir_;
};

ScratchDir* BadInput::dir_ = nullptr;

struct Row {
  std::vector<std::string> args;
  std::string needle;  // a substring of the error message
};

// match LEFT RIGHT ARGS...
std::vector<std::string> M(std::vector<std::string> rest) {
  std::vector<std::string> args = {"match"};
  args.insert(args.end(), rest.begin(), rest.end());
  return args;
}

TEST_F(BadInput, Images) {
  const std::vector<Row> rows = {
      // Broken images as the left input.
      {M({"trunc.png", "right.png", "-o", "out.pfm"}), "trunc.png"},
      {M({"garbage.png", "right.png", "-o", "out.pfm"}), "garbage.png"},
      {M({"huge.png", "right.png", "-o", "out.pfm"}), "huge.png"},
      {M({"trunc.pfm", "right.png", "-o", "out.pfm"}), "trunc.pfm"},
      {M({"garbage.pfm", "right.png", "-o", "out.pfm"}), "garbage.pfm"},
      {M({"huge.pfm", "right.png", "-o", "out.pfm"}), "huge.pfm"},
      {M({"missing.png", "right.png", "-o", "out.pfm"}), "missing.png"},
      {M({"left.png", "trunc.png", "-o", "out.pfm"}), "trunc.png"},
  };
  for (const Row& row : rows) ExpectCleanFailure(row.args, row.needle);
}

TEST_F(BadInput, NonFiniteImages) {
  const std::vector<Row> rows = {
      // NaN / INF pixels.
      {M({"nan.pfm", "nan.pfm", "-o", "out.pfm"}), "NaN"},
      {M({"inf.tiff", "inf.tiff", "-o", "out.pfm"}), "inf.tiff"},
  };
  for (const Row& row : rows) ExpectCleanFailure(row.args, row.needle);
}

TEST_F(BadInput, Geometry) {
  const std::vector<Row> rows = {
      // Geometry.
      {M({"left.png", "right80.png", "-o", "out.pfm"}), "80x64"},
      {M({"one.png", "one.png", "-o", "out.pfm"}), "wider than the image (1 px)"},
      {M({"one.png", "one.png", "--max-disp", "1", "-o", "out.pfm"}), "1x1"},
      {M({"narrow.png", "narrow.png", "--max-disp", "48", "-o", "out.pfm"}), "wider than the image (40 px)"},
      {M({"left.png", "right.png", "--max-disp", "1000", "-o", "out.pfm"}), "1000 levels"},
      {M({"left.png", "right.png", "--min-disp", "10", "--max-disp", "5", "-o", "out.pfm"}), "[10, 5)"},
      {M({"left.png", "right.png", "--min-disp", "-5", "-o", "out.png"}), "write a .pfm"},
  };
  for (const Row& row : rows) ExpectCleanFailure(row.args, row.needle);
}

TEST_F(BadInput, OutputPaths) {
  const std::vector<Row> rows = {
      // Unwritable outputs (tests may run as root: paths below a regular file or a missing folder).
      {M({"left.png", "right.png", "-o", "/dev/null/out.pfm"}), "'/dev/null' is not a directory"},
      {M({"left.png", "right.png", "-o", "no_such_dir/out.pfm"}), "no_such_dir"},
      {M({"left.png", "right.png", "-o", "left.png/out.pfm"}), "'left.png' is not a directory"},
      {M({"left.png", "right.png", "-o", "dir.pfm"}), "'dir.pfm' is a directory"},
      {M({"left.png", "right.png", "-o", "out.txt"}), "out.txt"},
      {M({"left.png", "right.png", "--color", "/dev/null/c.png"}), "/dev/null"},
      // /proc passes the up-front check for root but refuses the file: -o must be removed again.
      {M({"left.png", "right.png", "-p", "sad", "-o", "out.pfm", "--color", "/proc/c.png"}), "/proc/c.png"},
  };
  for (const Row& row : rows) ExpectCleanFailure(row.args, row.needle);
}

TEST_F(BadInput, Weights) {
  const std::vector<Row> rows = {
      // Weights.
      {M({"left.png", "right.png", "-p", "sad", "--weights", "none.safetensors"}), "none.safetensors"},
      {M({"left.png", "right.png", "-p", "sad", "--weights", "not_weights.safetensors"}), "not a safetensors"},
      {M({"left.png", "right.png", "-p", "sad", "--weights", "short_header.safetensors"}), "short_header"},
      {M({"left.png", "right.png", "-p", "sad", "--weights", "empty_dataset"}), "not a regular file"},
  };
  for (const Row& row : rows) ExpectCleanFailure(row.args, row.needle);
}

TEST_F(BadInput, PipelineSpecs) {
  const std::vector<Row> rows = {
      // Pipeline specs.
      {M({"left.png", "right.png", "-p", "census >", "-o", "out.pfm"}), "^"},
      {M({"left.png", "right.png", "-p", "census(w=9 > wta", "-o", "out.pfm"}), "^"},
      {M({"left.png", "right.png", "-p", "cenus > sgm > wta", "-o", "out.pfm"}), "cenus"},
      {M({"left.png", "right.png", "-p", "census(w=9,w=7) > wta", "-o", "out.pfm"}), "^"},
      {M({"left.png", "right.png", "-p", "census(w=) > wta", "-o", "out.pfm"}), "^"},
      {M({"left.png", "right.png", "-p", "census", "-o", "out.pfm"}), "disparity"},
      {M({"left.png", "right.png", "-p", "wta > census", "-o", "out.pfm"}), "wta"},
      {M({"left.png", "right.png", "-p", "census > sgm > wta > lr_check", "-o", "out.pfm"}), "lr_check"},
      {M({"left.png", "right.png", "-p", "bad.yaml", "-o", "out.pfm"}), "bad.yaml"},
      {M({"left.png", "right.png", "-p", "wrong_schema.json", "-o", "out.pfm"}), "wrong_schema.json"},
      {M({"left.png", "right.png", "-p", "missing.yaml", "-o", "out.pfm"}), "missing.yaml"},
  };
  for (const Row& row : rows) ExpectCleanFailure(row.args, row.needle);
}

TEST_F(BadInput, Flags) {
  const std::vector<Row> rows = {
      // Flags.
      {M({"left.png", "right.png", "--threads", "0"}), "--threads"},
      {M({"left.png", "right.png", "--max-memory", "12q"}), "--max-memory"},
      {M({"left.png", "right.png", "--tile", "-3"}), "--tile"},
      {M({"left.png", "right.png", "--tile-overlap", "-1"}), "--tile-overlap"},
      {M({"left.png"}), "RIGHT"},
  };
  for (const Row& row : rows) ExpectCleanFailure(row.args, row.needle);
}

TEST_F(BadInput, Viz) {
  const std::vector<Row> rows = {
      // viz: broken disparity and ground truth, unwritable output.
      {{"viz", "trunc.pfm", "-o", "v.png"}, "trunc.pfm"},
      {{"viz", "garbage.pfm", "-o", "v.png"}, "garbage.pfm"},
      {{"viz", "huge.pfm", "-o", "v.png"}, "huge.pfm"},
      {{"viz", "gt.pfm", "--gt", "trunc.pfm", "--error-map", "e.png"}, "trunc.pfm"},
      {{"viz", "gt.pfm", "--gt", "huge.png", "--error-map", "e.png"}, "huge.png"},
      {{"viz", "gt.pfm", "--gt", "garbage.png", "--error-map", "e.png"}, "garbage.png"},
      {{"viz", "gt.pfm", "--gt", "right80.png", "--png-scale", "1", "--error-map", "e.png"}, "80"},
      {{"viz", "gt.pfm", "-o", "/dev/null/v.png"}, "/dev/null"},
  };
  for (const Row& row : rows) ExpectCleanFailure(row.args, row.needle);
}

TEST_F(BadInput, Eval) {
  const std::vector<Row> rows = {
      // eval: empty or missing data, broken ground truth, unwritable results.
      {{"eval", "--data", "empty_dataset", "-p", "sad"}, "empty_dataset"},
      {{"eval", "--data", "no_such_data", "-p", "sad"}, "no_such_data"},
      {{"eval", "--data", "scene_hugegt", "-p", "sad"}, "1000000x1000000"},
      {{"eval", "--data", "scene_badgt", "-p", "sad"}, "disp0GT.pfm"},
      {{"eval", "--data", "scene_badgt", "-p", "sad", "--results", "/dev/null/r.json"}, "/dev/null"},
      {{"eval", "--data", "scene_badgt", "-p", "sad", "--results", "r.json"}, "disp0GT.pfm"},
      {{"eval", "--data", "scene_badgt", "-p", "sad", "--out", "submission"}, "disp0GT.pfm"},
      {{"eval", "--data", "scene_badgt", "-p", "sad", "--out", "/dev/null/submission"}, "/dev/null"},
      {{"eval", "--data", "scene_badgt", "-p", "sad", "--weights", "not_weights.safetensors"}, "not a safetensors"},
  };
  for (const Row& row : rows) ExpectCleanFailure(row.args, row.needle);
}

// A value of the wrong type for `type`, or empty when the type accepts any text.
std::string WrongValue(OptionType type) {
  switch (type) {
    case OptionType::kInt: return "2.5x";
    case OptionType::kFloat: return "abc";
    case OptionType::kBool: return "maybe";
    case OptionType::kChoice: return "no_such_choice";
    case OptionType::kString: return "";
  }
  return "";
}

// Every option of every registered stage, given a wrong-type value: BuildPipeline throws a
// SpecError whose caret spans exactly the value. The CLI (which calls BuildPipeline) is run for
// the first such option of each stage only: each run costs ~0.25 s of process start-up.
TEST_F(BadInput, EveryStageOptionRejectsAWrongTypeValue) {
  RegisterBuiltinStages();
  int checked = 0, cli_runs = 0;
  for (const StageInfo* stage : StageRegistry::Global().List()) {
    bool ran_cli = false;
    for (const OptionInfo& option : stage->options) {
      const std::string value = WrongValue(option.type);
      if (value.empty()) continue;  // strings accept any text
      const std::string text = stage->name + "(" + option.key + "=" + value + ")";
      SCOPED_TRACE(text);
      try {
        BuildPipeline(ParsePipelineSpec(text), StageRegistry::Global());
        ADD_FAILURE() << "accepted";
      } catch (const SpecError& e) {
        EXPECT_EQ(e.text().substr(e.span().position, e.span().length), value) << e.what();
        EXPECT_NE(std::string(e.what()).find("^"), std::string::npos) << e.what();
        EXPECT_NE(std::string(e.what()).find(option.key), std::string::npos) << e.what();
      }
      if (!ran_cli) {
        ExpectCleanFailure({"match", "left.png", "right.png", "-p", text, "-o", "out.pfm"}, "^");
        ran_cli = true;
        ++cli_runs;
      }
      ++checked;
    }
  }
  EXPECT_GT(checked, 20);
  EXPECT_GT(cli_runs, 5);
  std::printf("%d stage options checked, %d through the CLI\n", checked, cli_runs);
}

// Out-of-range numbers: every numeric option either accepts an extreme value or rejects it with
// a SpecError pointing into that stage; none may throw anything else.
TEST_F(BadInput, EveryNumericOptionHandlesExtremeValues) {
  RegisterBuiltinStages();
  int rejected = 0;
  std::vector<std::string> accepted;
  for (const StageInfo* stage : StageRegistry::Global().List()) {
    for (const OptionInfo& option : stage->options) {
      if (option.type != OptionType::kInt && option.type != OptionType::kFloat) continue;
      for (const std::string value : {"-1000000000", "1000000000", "nan"}) {
        if (option.type == OptionType::kInt && value == "nan") continue;
        const std::string text = stage->name + "(" + option.key + "=" + value + ")";
        SCOPED_TRACE(text);
        try {
          BuildPipeline(ParsePipelineSpec(text), StageRegistry::Global());
          accepted.push_back(text);
        } catch (const SpecError& e) {
          EXPECT_NE(std::string(e.what()).find("^"), std::string::npos) << e.what();
          EXPECT_LE(e.span().position + e.span().length, text.size());
          ++rejected;
        } catch (const std::exception& e) {
          ADD_FAILURE() << "not a SpecError: " << e.what();
        }
      }
    }
  }
  EXPECT_GT(rejected, 20);
  std::printf("%d extreme values rejected, %zu accepted:", rejected, accepted.size());
  for (const auto& a : accepted) std::printf(" %s", a.c_str());
  std::printf("\n");
}

}  // namespace
}  // namespace stereo
