// stereo viz DISP: colour map, and with --gt an error map plus EPE / bad-2.0.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <vector>

#include "cli_util.h"
#include "commands.h"
#include "flags.h"
#include "stereo/core/io.h"

namespace stereo::cli {

int RunViz(int argc, char** argv) {
  std::string disparity_path, gt_path, output, error_output;
  std::string min_text, max_text, png_scale_text, range_text = "map";
  FlagParser flags("viz", "DISP [flags]",
                   "Writes a colour-coded disparity map (jet-like from --min to --max, invalid = black). With\n"
                   "--gt it also writes an error map (|d - gt| from blue = good to red = bad, 2 px in the middle;\n"
                   "no GT = black, no estimate = white) and prints EPE (mean |d - gt| over pixels with GT and an\n"
                   "estimate) and bad-2.0 (percent of GT pixels with error > 2 px or no estimate).");
  flags.Positional("DISP", &disparity_path, "disparity map: .pfm, KITTI 16-bit .png, or 8-bit .png with --png-scale");
  flags.String("", "--gt", &gt_path, "GT", "ground-truth disparity (same formats)");
  flags.String("-o", "--output", &output, "OUT.png", "colour map output (default: none)");
  flags.String("", "--error-map", &error_output, "OUT.png",
               "error map output (default with --gt and -o: OUT_error.png next to -o)");
  flags.String("", "--min", &min_text, "D", "disparity shown as the coldest colour (default: the map's minimum)");
  flags.String("", "--max", &max_text, "D", "disparity shown as the hottest colour (default: the map's maximum)");
  flags.String("", "--range", &range_text, "map|gt|pN",
               "colour range when --min/--max are not given: the map's min..max, the GT's min..max (needs\n"
               "                          --gt), or the map's N-th..(100-N)-th percentiles (e.g. p2) so outliers do not\n"
               "                          wash out the map");
  flags.String("", "--png-scale", &png_scale_text, "S", "divisor for 8-bit PNG disparities (Middlebury: 1..16)");
  if (!flags.Parse(argc, argv)) return 0;

  auto parse_float = [](const std::string& text, const std::string& flag, float fallback) {
    if (text.empty()) return fallback;
    float value = 0.0f;
    std::string error;
    if (!ParseFloatOption(text, &value, &error)) throw UsageError(flag + ": " + error);
    return value;
  };
  const float min_d = parse_float(min_text, "--min", 0.0f);
  const float max_d = parse_float(max_text, "--max", 0.0f);
  const float png_scale = parse_float(png_scale_text, "--png-scale", 0.0f);
  if (!min_text.empty() && !max_text.empty() && max_d <= min_d) {
    throw UsageError("--max (" + max_text + ") must be greater than --min (" + min_text + ")");
  }
  if (output.empty() && gt_path.empty()) throw UsageError("nothing to do: give -o OUT.png and/or --gt GT");
  float percentile = -1.0f;
  if (range_text == "gt") {
    if (gt_path.empty()) throw UsageError("--range gt needs --gt");
  } else if (range_text.size() > 1 && range_text[0] == 'p') {
    std::string error;
    if (!ParseFloatOption(range_text.substr(1), &percentile, &error) || percentile < 0.0f || percentile >= 50.0f) {
      throw UsageError("--range: expected map, gt or pN with 0 <= N < 50 (e.g. p2), got '" + range_text + "'");
    }
  } else if (range_text != "map") {
    throw UsageError("--range: expected map, gt or pN with 0 <= N < 50 (e.g. p2), got '" + range_text + "'");
  }
  if (!output.empty()) CheckOutputPath(output, {".png"}, "-o");
  if (error_output.empty() && !gt_path.empty() && !output.empty()) {
    error_output = output.substr(0, output.size() - 4) + "_error.png";
  }
  if (!error_output.empty()) {
    if (gt_path.empty()) throw UsageError("--error-map needs --gt");
    CheckOutputPath(error_output, {".png"}, "--error-map");
  }

  CheckDistinctPaths({{"-o", output}, {"--error-map", error_output}}, {{"DISP", disparity_path}, {"--gt", gt_path}});
  // The library asks for an 8-bit PNG's scale by its option name; here it is a flag.
  auto read = [&](const std::string& path) {
    try {
      return io::ReadDisparity(path, png_scale);
    } catch (const InvalidArgument& e) {
      if (png_scale > 0.0f || FileExtension(path) != ".png") throw;
      throw InvalidArgument(std::string(e.what()) + "; give it with --png-scale S");
    }
  };
  const DisparityMap disparity = read(disparity_path);
  DisparityMap gt;
  if (!gt_path.empty()) {
    gt = read(gt_path);
    if (gt.width() != disparity.width() || gt.height() != disparity.height()) {
      throw InvalidArgument("'" + gt_path + "' is " + std::to_string(gt.width()) + "x" + std::to_string(gt.height()) +
                            " but '" + disparity_path + "' is " + std::to_string(disparity.width()) + "x" +
                            std::to_string(disparity.height()));
    }
  }

  // When only one bound is given, the other comes from the map's valid values.
  float lo = min_d, hi = max_d;
  if (min_text.empty() || max_text.empty()) {
    // An explicit loop: cv::compare-based NaN masks proved unreliable in this OpenCV build.
    const DisparityMap& source = range_text == "gt" ? gt : disparity;
    std::vector<float> valid;
    valid.reserve(static_cast<size_t>(source.width()) * source.height());
    for (int y = 0; y < source.height(); ++y) {
      for (int x = 0; x < source.width(); ++x) {
        const float d = source.at(y, x);
        if (DisparityMap::IsValid(d)) valid.push_back(d);
      }
    }
    float vmin = 0.0f, vmax = 0.0f;
    if (!valid.empty()) {
      std::sort(valid.begin(), valid.end());
      const double p = percentile > 0.0f ? percentile / 100.0 : 0.0;
      const size_t last = valid.size() - 1;
      vmin = valid[static_cast<size_t>(p * last + 0.5)];
      vmax = valid[last - static_cast<size_t>(p * last + 0.5)];
    }
    if (min_text.empty()) lo = vmin;
    if (max_text.empty()) hi = vmax;
  }
  // Render first, then write all outputs together, so a failure leaves no file behind.
  cv::Mat colored, error_map;
  if (!output.empty()) colored = io::ColorizeDisparity(disparity, lo, hi);
  if (!gt.empty() && !error_output.empty()) error_map = io::ErrorMap(disparity, gt, 2.0f);
  std::vector<OutputWrite> writes;
  if (!colored.empty()) writes.push_back({output, [&] { io::WriteImage(output, colored); }});
  if (!error_map.empty()) writes.push_back({error_output, [&] { io::WriteImage(error_output, error_map); }});
  WriteOutputs(writes);
  if (!gt.empty()) {
    double sum = 0.0;
    size_t with_gt = 0, with_both = 0, bad = 0;
    for (int y = 0; y < gt.height(); ++y) {
      for (int x = 0; x < gt.width(); ++x) {
        const float g = gt.at(y, x), d = disparity.at(y, x);
        if (!DisparityMap::IsValid(g)) continue;
        ++with_gt;
        if (!DisparityMap::IsValid(d)) { ++bad; continue; }
        const double error = std::fabs(d - g);
        sum += error;
        ++with_both;
        if (error > 2.0) ++bad;
      }
    }
    std::printf("gt pixels  %zu\nestimated  %zu (%.2f%%)\nEPE        %.4f px\nbad-2.0    %.2f%%\n", with_gt,
                with_both, with_gt ? 100.0 * with_both / with_gt : 0.0, with_both ? sum / with_both : 0.0,
                with_gt ? 100.0 * bad / with_gt : 0.0);
  }
  if (!output.empty()) std::printf("wrote      %s\n", output.c_str());
  if (!error_output.empty()) std::printf("wrote      %s\n", error_output.c_str());
  return 0;
}

}  // namespace stereo::cli
