// stereo match LEFT RIGHT: one pair through one pipeline; every check happens before any output.
#include <cstdio>
#include <iostream>

#include "cli_util.h"
#include "commands.h"
#include "flags.h"
#include "stereo/core/io.h"
#include "stereo/core/parallel.h"
#include "stereo/core/pipeline.h"
#include "stereo/core/registry.h"

namespace stereo::cli {

int RunMatch(int argc, char** argv) {
  std::string left_path, right_path, spec_argument, output, color, weights;
  std::optional<int> min_disp, max_disp;
  size_t max_memory = 0;
  int threads = -1;
  bool quiet = false;
  FlagParser flags("match", "LEFT RIGHT [flags]",
                   "Computes the left-view disparity of a rectified stereo pair and prints per-stage wall time\n"
                   "and peak memory. Nothing is written unless every input, option and output path checks out;\n"
                   "outputs are written atomically (never a partial file).");
  flags.Positional("LEFT", &left_path, "left image (PNG, PPM, PGM, JPEG, TIFF; 8/16-bit, gray or colour)");
  flags.Positional("RIGHT", &right_path, "right image, same size and channels as LEFT");
  flags.String("-p", "--pipeline", &spec_argument, "SPEC",
               "pipeline: a preset name (`stereo presets`), a .yaml/.json spec file, or a text spec such as\n"
               "                          'census(w=9,h=7) > sgm(paths=8) > wta' (default: sgm, else sad)");
  flags.OptionalInt("", "--min-disp", &min_disp, "smallest disparity searched (default: the spec's min_disp, else 0)");
  flags.OptionalInt("", "--max-disp", &max_disp,
                    "disparity search bound, exclusive: range [min, max) (default: the spec's max_disp, else 64)");
  flags.String("-o", "--output", &output, "OUT",
               "left disparity: .pfm (float, INF = invalid, Middlebury) or .png (KITTI 16-bit, d*256, 0 = invalid)");
  flags.String("", "--color", &color, "OUT.png", "colour-coded disparity image (invalid = black)");
  flags.String("", "--weights", &weights, "FILE", "weights file (safetensors) for learned stages");
  flags.Bytes("--max-memory", &max_memory,
              "budget for one stage's big buffers, with k/M/G suffixes (powers of 1024); 0 = no limit");
  flags.Int("", "--threads", &threads, "worker threads, -1 = all cores (results do not depend on it)");
  flags.Bool("--quiet", &quiet, "print nothing but errors");
  if (!flags.Parse(argc, argv)) return 0;

  // 1. The pipeline and the range (no file touched yet).
  const PipelineSpec spec = ResolveSpecArgument(spec_argument);
  Pipeline pipeline = BuildPipeline(spec, StageRegistry::Global());
  StereoFrame frame;
  ResolveRange(spec, min_disp, max_disp, &frame.min_disparity, &frame.max_disparity);

  // 2. Output paths.
  if (!output.empty()) {
    CheckOutputPath(output, {".pfm", ".png"}, "-o");
    if (FileExtension(output) == ".png" && (frame.min_disparity < 0 || frame.max_disparity > 256)) {
      throw InvalidArgument("-o '" + output + "': KITTI 16-bit PNGs hold disparities in [0, 256) but the range is [" +
                            std::to_string(frame.min_disparity) + ", " + std::to_string(frame.max_disparity) +
                            "); write a .pfm instead");
    }
  }
  if (!color.empty()) CheckOutputPath(color, {".png"}, "--color");
  if (!weights.empty()) CheckInputFile(weights, "weights file");
  if (threads == 0 || threads < -1) throw UsageError("--threads: expected -1 or a positive count, got " + std::to_string(threads));

  // 3. Inputs.
  frame.left = io::ReadImage(left_path);
  frame.right = io::ReadImage(right_path);
  ValidateFrame(frame);

  // 4. Run.
  Context context;
  context.num_threads = threads;
  context.max_memory_bytes = max_memory;
  context.weights_path = weights;
  pipeline.Run(context, &frame);
  if (frame.disparity.empty()) throw Error("pipeline '" + spec.ToString() + "' left no disparity map");

  // 5. Outputs: render everything first, then write, so a failing encoder writes nothing.
  cv::Mat colored;
  if (!color.empty()) {
    colored = io::ColorizeDisparity(frame.disparity, static_cast<float>(frame.min_disparity),
                                    static_cast<float>(frame.max_disparity - 1));
  }
  if (!output.empty()) io::WriteDisparity(output, frame.disparity);
  if (!color.empty()) io::WriteImage(color, colored);

  if (!quiet) {
    std::printf("pipeline  %s\n", spec.ToString().c_str());
    std::printf("image     %dx%d, %d channel(s); disparity range [%d, %d); %d thread(s)\n", frame.left.width(),
                frame.left.height(), frame.left.channels(), frame.min_disparity, frame.max_disparity, NumThreads());
    std::printf("%-18s %10s %14s\n", "stage", "wall ms", "peak RSS");
    double total = 0.0;
    for (const StageTiming& t : pipeline.timings()) {
      std::printf("%-18s %10.1f %14s\n", t.name.c_str(), t.wall_ms, FormatBytes(t.peak_rss_bytes).c_str());
      total += t.wall_ms;
    }
    std::printf("%-18s %10.1f %14s\n", "total", total, FormatBytes(PeakRssBytes()).c_str());
    std::printf("density   %.1f%% valid\n", 100.0 * frame.disparity.Density());
    if (!output.empty()) std::printf("wrote     %s\n", output.c_str());
    if (!color.empty()) std::printf("wrote     %s\n", color.c_str());
  }
  return 0;
}

}  // namespace stereo::cli
