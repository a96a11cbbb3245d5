// stereo match LEFT RIGHT: one pair through one pipeline; every check happens before any output.
#include <algorithm>
#include <cstdio>
#include <iostream>

#include "cli_util.h"
#include "commands.h"
#include "flags.h"
#include "stereo/core/io.h"
#include "stereo/core/options.h"
#include "stereo/base/parallel.h"
#include "stereo/core/pipeline.h"
#include "stereo/core/registry.h"
#include "stereo/core/tiling.h"
#include "stereo/stages/builtin.h"
#include "stereo/stages/match.h"

namespace stereo::cli {

int RunMatch(int argc, char** argv) {
  std::string left_path, right_path, spec_argument, output, color, weights, tile;
  std::optional<int> min_disp, max_disp;
  size_t max_memory = 0;
  int threads = -1;
  int tile_overlap = TilingOptions().overlap_rows;
  bool quiet = false;
  bool no_fuse = false;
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
                    "disparity search bound, exclusive: range [min, max) (default: the spec's max_disp, else\n"
                    "                          the image width / 8 rounded up to a multiple of 16, within 16..256)");
  flags.String("-o", "--output", &output, "OUT",
               "left disparity: .pfm (float, INF = invalid, Middlebury) or .png (KITTI 16-bit, d*256, 0 = invalid)");
  flags.String("", "--color", &color, "OUT.png", "colour-coded disparity image (invalid = black)");
  flags.String("", "--weights", &weights, "FILE", "weights file (safetensors) for learned stages");
  flags.Bytes("--max-memory", &max_memory,
              "budget for one stage's big buffers, with k/M/G suffixes (powers of 1024); 0 = no limit");
  flags.String("", "--tile", &tile, "auto|N",
               "process the image in horizontal bands of N rows (full width), or of as many rows as\n"
               "                          --max-memory allows (auto); results differ from untiled ones only near\n"
               "                          band seams (default: untiled)");
  flags.Int("", "--tile-overlap", &tile_overlap, "rows run above and below each band and then dropped, >= 0");
  flags.Int("", "--threads", &threads, "worker threads, -1 = all cores (results do not depend on it)");
  flags.Bool("--quiet", &quiet, "print nothing but errors");
  flags.Bool("--no-fuse", &no_fuse,
             "run every stage on its own: no fused kernels (e.g. census>sgm>wta), same results");
  if (!flags.Parse(argc, argv)) return 0;
  if (flags.Given("--pipeline") && spec_argument.empty()) {
    throw UsageError("-p: empty pipeline; omit -p for the default (" + DefaultPresetName() + ") or see `stereo presets`");
  }
  if (flags.Given("--tile-overlap") && tile.empty()) {
    throw UsageError("--tile-overlap applies only with --tile (auto or a row count); add --tile or drop it");
  }
  threads = CheckThreads(threads, quiet);

  // 1. The pipeline and the range (no file touched yet).
  if (!weights.empty()) CheckWeightsFile(weights);
  const PipelineSpec spec = ApplyWeightsOption(ResolveSpecArgument(spec_argument), weights, StageRegistry::Global());
  Pipeline pipeline = BuildPipeline(spec, StageRegistry::Global());
  StereoFrame frame;
  // Without a bound from the flags or the spec, it comes from the image width (step 3); until
  // then a provisional bound 16 above the minimum keeps the range checks meaningful.
  const bool derive_max = !max_disp && !spec.max_disparity;
  const std::optional<int> provisional_max = min_disp.value_or(spec.min_disparity.value_or(0)) + 16;
  ResolveRange(spec, min_disp, derive_max ? provisional_max : max_disp, &frame.min_disparity, &frame.max_disparity);

  // 2. Output paths.
  // Checked again once a default bound comes from the image width.
  auto check_png_range = [&] {
    if (!output.empty() && FileExtension(output) == ".png" && (frame.min_disparity < 0 || frame.max_disparity > 256)) {
      throw InvalidArgument("-o '" + output + "': KITTI 16-bit PNGs hold disparities in [0, 256) but the range is [" +
                            std::to_string(frame.min_disparity) + ", " + std::to_string(frame.max_disparity) +
                            "); write a .pfm instead");
    }
  };
  if (!output.empty()) CheckOutputPath(output, {".pfm", ".png"}, "-o");
  check_png_range();
  if (!color.empty()) CheckOutputPath(color, {".png"}, "--color");
  CheckDistinctPaths({{"-o", output}, {"--color", color}},
                     {{"LEFT", left_path}, {"RIGHT", right_path}, {"--weights", weights}});
  TilingOptions tiling;
  tiling.overlap_rows = tile_overlap;
  if (tile_overlap < 0) throw UsageError("--tile-overlap: expected rows >= 0, got " + std::to_string(tile_overlap));
  if (!tile.empty() && tile != "auto") {
    std::string error;
    if (!ParseIntOption(tile, &tiling.band_rows, &error) || tiling.band_rows < 1) {
      throw UsageError("--tile: expected 'auto' or a positive row count, got '" + tile + "'");
    }
  }

  // 3. Inputs.
  frame.left = io::ReadImage(left_path);
  frame.right = io::ReadImage(right_path);
  const int channels_before[2] = {frame.left.channels(), frame.right.channels()};
  if (MatchChannels(&frame.left, &frame.right) && !quiet) {
    std::fprintf(stderr, "note: %s is gray and %s is colour; matching both in gray\n",
                 channels_before[0] == 1 ? "LEFT" : "RIGHT", channels_before[0] == 1 ? "RIGHT" : "LEFT");
  }
  if (derive_max) {
    // No bound given: one from the image width (DefaultMaxDisparity), above the range's minimum.
    const int width = frame.left.width();
    frame.max_disparity = std::max(DefaultMaxDisparity(width), frame.min_disparity + 16);
    if (!quiet) {
      std::fprintf(stderr,
                   "note: no --max-disp given: searching [%d, %d) for the %d px wide image (width / 8 rounded "
                   "up to a multiple of 16, 16..256); pass --max-disp to change it\n",
                   frame.min_disparity, frame.max_disparity, width);
    }
    check_png_range();
  }
  ValidateFrame(frame);

  // 4. Run.
  Context context;
  context.num_threads = threads;
  context.max_memory_bytes = max_memory;
  ProgressBar bar("match", !quiet);
  context.progress = bar.callback();
  context.fuse = !no_fuse;
  TilingReport tiled;
  if (tile.empty()) {
    try {
      pipeline.Run(context, &frame);
    } catch (const ResourceError& e) {
      throw ResourceError(std::string(e.what()) + "; raise --max-memory, or rerun with --tile auto to process the image in bands of rows");
    }
    tiled.num_bands = 1;
    tiled.band_rows = frame.left.height();
    tiled.timings = pipeline.timings();
  } else {
    try {
      tiled = RunTiled(pipeline, context, &frame, tiling);
    } catch (const ResourceError& e) {
      throw ResourceError(std::string(e.what()) + " (--max-memory, --tile-overlap)");
    }
  }
  bar.Finish();
  if (frame.disparity.empty()) throw Error("pipeline '" + spec.ToString() + "' left no disparity map");

  // 5. Outputs: render everything first, then write, so a failing encoder writes nothing.
  cv::Mat colored;
  if (!color.empty()) {
    colored = io::ColorizeDisparity(frame.disparity, static_cast<float>(frame.min_disparity),
                                    static_cast<float>(frame.max_disparity - 1));
  }
  std::vector<OutputWrite> writes;
  if (!output.empty()) writes.push_back({output, [&] { io::WriteDisparity(output, frame.disparity); }});
  if (!color.empty()) writes.push_back({color, [&] { io::WriteImage(color, colored); }});
  WriteOutputs(writes);

  if (!quiet) {
    std::printf("pipeline  %s\n", spec.ToString().c_str());
    std::printf("image     %dx%d, %d channel(s); disparity range [%d, %d); %d thread(s)\n", frame.left.width(),
                frame.left.height(), frame.left.channels(), frame.min_disparity, frame.max_disparity, EffectiveThreads(threads));
    if (!tile.empty()) {
      std::printf("tiling    %d band(s) of up to %d rows, %d overlap rows\n", tiled.num_bands, tiled.band_rows,
                  tiled.overlap_rows);
    }
    std::printf("%-18s %10s %10s %14s\n", "stage", "wall ms", "cpu ms", "peak RSS");
    int fused_steps = 0;
    double total = 0.0, total_cpu = 0.0;  // cpu: all threads of the process
    for (const StageTiming& t : tiled.timings) {
      std::printf("%-18s %10.1f %10.1f %14s%s\n", t.name.c_str(), t.wall_ms, t.cpu_ms,
                  FormatBytes(t.peak_rss_bytes).c_str(), t.fused ? "  (fused)" : "");
      fused_steps += t.fused;
      total += t.wall_ms;
      total_cpu += t.cpu_ms;
    }
    std::printf("%-18s %10.1f %10.1f %14s\n", "total", total, total_cpu, FormatBytes(PeakRssBytes()).c_str());
    if (fused_steps > 0) std::printf("fused     stages joined by '>' ran as one kernel (--no-fuse: one by one)\n");
    std::printf("density   %.1f%% valid\n", 100.0 * frame.disparity.Density());
    if (!output.empty()) std::printf("wrote     %s\n", output.c_str());
    if (!color.empty()) std::printf("wrote     %s\n", color.c_str());
    if (output.empty() && color.empty()) std::printf("wrote     nothing (no -o or --color given)\n");
  }
  return 0;
}

}  // namespace stereo::cli
