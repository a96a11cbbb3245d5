// stereo bench LEFT RIGHT -p SPEC: the pipeline against cv::StereoSGBM (3-way and full-DP "hh"),
// alternating runs in one process on the same pair and range.
#include <chrono>
#include <cstdio>
#include <fstream>
#include <map>

#include <opencv2/calib3d.hpp>

#include "cli_util.h"
#include "stereo/stages/builtin.h"
#include "commands.h"
#include "flags.h"
#include "stereo/core/cost_volume.h"
#include "stereo/core/io.h"
#include "stereo/core/parallel.h"
#include "stereo/core/registry.h"

namespace stereo::cli {
namespace {

// Resets VmHWM to the current RSS so each run's peak is its own (Linux >= 4.0; ignored elsewhere).
void ResetPeakRss() {
  std::ofstream clear("/proc/self/clear_refs");
  if (clear) clear << "5";
}

struct Series {
  std::vector<double> ms;
  std::vector<double> cpu_ms;  // process CPU time (all threads) of each run
  size_t peak_rss = 0;    // VmHWM after the run (includes everything resident before it)
  size_t peak_extra = 0;  // VmHWM after minus VmRSS before: what the run itself added at peak
};

std::string JsonNumber(double v) {
  char buffer[64];
  std::snprintf(buffer, sizeof(buffer), "%.4f", v);
  return buffer;
}

}  // namespace

int RunBench(int argc, char** argv) {
  std::string left_path, right_path, spec_argument;
  std::optional<int> min_disp, max_disp;
  int runs = 5, threads = -1;
  bool json = false, no_baseline = false;
  FlagParser flags("bench", "LEFT RIGHT [-p SPEC] [flags]",
                   "Times a pipeline and OpenCV's cv::StereoSGBM (MODE_SGBM_3WAY and MODE_HH, block 5, P1/P2 =\n"
                   "8/32 * channels * 25, same range rounded up to a multiple of 16 as SGBM requires) on the same\n"
                   "pair, alternating runs. Prints median wall ms, ms per megapixel-disparity, peak RSS per\n"
                   "method (VmHWM, reset before each run via /proc/self/clear_refs), pipeline/baseline ratios,\n"
                   "and the median process CPU time of each method and stage with its ratio (compare those on\n"
                   "a busy machine, where wall times mostly measure the other load).");
  flags.Positional("LEFT", &left_path, "left image");
  flags.Positional("RIGHT", &right_path, "right image");
  flags.String("-p", "--pipeline", &spec_argument, "SPEC", "pipeline spec, preset or file (default: sgm, else sad)");
  flags.OptionalInt("", "--min-disp", &min_disp, "smallest disparity (default: spec, else 0)");
  flags.OptionalInt("", "--max-disp", &max_disp, "exclusive disparity bound (default: spec, else 64)");
  flags.Int("", "--runs", &runs, "timed runs per method (after one warm-up run each), 1..1000");
  flags.Int("", "--threads", &threads, "worker threads for the pipeline and for OpenCV, -1 = all cores");
  flags.Bool("--json", &json, "print one JSON object instead of a table");
  flags.Bool("--no-baseline", &no_baseline, "time only the pipeline");
  if (!flags.Parse(argc, argv)) return 0;
  if (runs < 1 || runs > 1000) throw UsageError("--runs: expected 1..1000, got " + std::to_string(runs));
  if (flags.Given("--pipeline") && spec_argument.empty()) {
    throw UsageError("-p: empty pipeline; omit -p for the default (" + DefaultPresetName() + ") or see `stereo presets`");
  }
  threads = CheckThreads(threads, json);

  const PipelineSpec spec = ResolveSpecArgument(spec_argument);
  Pipeline pipeline = BuildPipeline(spec, StageRegistry::Global());
  StereoFrame frame;
  ResolveRange(spec, min_disp, max_disp, &frame.min_disparity, &frame.max_disparity);
  frame.left = io::ReadImage(left_path);
  frame.right = io::ReadImage(right_path);
  ValidateFrame(frame);
  Context context;
  context.num_threads = threads;
  // The same number of threads for OpenCV's SGBM, so that ratios compare like with like.
  if (threads > 0) cv::setNumThreads(threads);

  const cv::Mat left8 = frame.left.ToU8(), right8 = frame.right.ToU8();
  const int channels = left8.channels();
  const int sgbm_disparities = (frame.num_disparities() + 15) / 16 * 16;
  auto make_sgbm = [&](int mode) {
    return cv::StereoSGBM::create(frame.min_disparity, sgbm_disparities, 5, 8 * channels * 25, 32 * channels * 25, 1,
                                  0, 10, 100, 1, mode);
  };
  const cv::Ptr<cv::StereoSGBM> sgbm_3way = make_sgbm(cv::StereoSGBM::MODE_SGBM_3WAY);
  const cv::Ptr<cv::StereoSGBM> sgbm_hh = make_sgbm(cv::StereoSGBM::MODE_HH);

  Series pipeline_series, three_way, hh;
  std::map<std::string, std::vector<double>> stage_ms, stage_cpu_ms;
  std::vector<std::string> stage_order;
  // `retained`: the pipeline's volume buffers kept for reuse from the previous run are its memory
  // too, so they do not count as "before" (cost_volume.h, Buffer reuse).
  auto time_it = [](Series* series, bool record, const std::function<void()>& body, bool retained = false) {
    ResetPeakRss();
    const size_t rss = CurrentRssBytes(), cached = retained ? CachedVolumeBytes() : 0;
    const size_t before = rss > cached ? rss - cached : 0;
    const double cpu_start = ProcessCpuMs();
    const auto start = std::chrono::steady_clock::now();
    body();
    const auto stop = std::chrono::steady_clock::now();
    if (!record) return;
    series->ms.push_back(std::chrono::duration<double, std::milli>(stop - start).count());
    series->cpu_ms.push_back(ProcessCpuMs() - cpu_start);
    const size_t peak = PeakRssBytes();
    series->peak_rss = std::max(series->peak_rss, peak);
    series->peak_extra = std::max(series->peak_extra, peak > before ? peak - before : size_t{0});
  };
  for (int run = 0; run <= runs; ++run) {
    const bool record = run > 0;  // run 0 warms caches and allocates reused buffers
    time_it(&pipeline_series, record, [&] {
      StereoFrame f;
      f.left = frame.left;
      f.right = frame.right;
      f.min_disparity = frame.min_disparity;
      f.max_disparity = frame.max_disparity;
      pipeline.Run(context, &f);
    }, /*retained=*/true);
    if (record) {
      std::map<std::string, int> seen;
      for (const StageTiming& t : pipeline.timings()) {
        const int n = ++seen[t.name];
        const std::string key = n == 1 ? t.name : t.name + "#" + std::to_string(n);
        if (stage_ms.count(key) == 0) stage_order.push_back(key);
        stage_ms[key].push_back(t.wall_ms);
        stage_cpu_ms[key].push_back(t.cpu_ms);
      }
    }
    if (no_baseline) continue;
    cv::Mat out;
    time_it(&three_way, record, [&] { sgbm_3way->compute(left8, right8, out); });
    time_it(&hh, record, [&] { sgbm_hh->compute(left8, right8, out); });
  }

  const double mpix_disp = frame.left.width() * static_cast<double>(frame.left.height()) / 1e6 * frame.num_disparities();
  const double p_ms = Median(pipeline_series.ms);
  if (json) {
    std::string out = "{\"pipeline\": \"" + spec.ToString() + "\", \"width\": " + std::to_string(frame.left.width()) +
                      ", \"height\": " + std::to_string(frame.left.height()) +
                      ", \"num_disparities\": " + std::to_string(frame.num_disparities()) +
                      ", \"runs\": " + std::to_string(runs) + ", \"threads\": " + std::to_string(NumThreads()) +
                      ", \"median_ms\": " + JsonNumber(p_ms) +
                      ", \"median_cpu_ms\": " + JsonNumber(Median(pipeline_series.cpu_ms)) +
                      ", \"ms_per_mpix_disp\": " + JsonNumber(p_ms / mpix_disp) +
                      ", \"peak_rss_bytes\": " + std::to_string(pipeline_series.peak_rss) +
                      ", \"peak_extra_bytes\": " + std::to_string(pipeline_series.peak_extra) + ", \"stages\": {";
    for (size_t i = 0; i < stage_order.size(); ++i) {
      out += (i ? ", " : "") + std::string("\"") + stage_order[i] + "\": " + JsonNumber(Median(stage_ms[stage_order[i]]));
    }
    out += "}, \"stages_cpu_ms\": {";
    for (size_t i = 0; i < stage_order.size(); ++i) {
      out += (i ? ", " : "") + std::string("\"") + stage_order[i] + "\": " + JsonNumber(Median(stage_cpu_ms[stage_order[i]]));
    }
    out += "}";
    if (!no_baseline) {
      auto entry = [&](const char* name, const Series& s) {
        const double ms = Median(s.ms);
        return std::string("\"") + name + "\": {\"median_ms\": " + JsonNumber(ms) +
               ", \"median_cpu_ms\": " + JsonNumber(Median(s.cpu_ms)) +
               ", \"ms_per_mpix_disp\": " + JsonNumber(ms / mpix_disp) +
               ", \"peak_rss_bytes\": " + std::to_string(s.peak_rss) +
               ", \"peak_extra_bytes\": " + std::to_string(s.peak_extra) + ", \"ratio\": " + JsonNumber(p_ms / ms) + "}";
      };
      out += ", \"baseline\": {" + entry("sgbm_3way", three_way) + ", " + entry("hh", hh) + "}";
    }
    std::printf("%s}\n", out.c_str());
    return 0;
  }
  std::printf("pair      %dx%d, %d disparities [%d, %d), %d run(s), %d thread(s)\n", frame.left.width(),
              frame.left.height(), frame.num_disparities(), frame.min_disparity, frame.max_disparity, runs,
              NumThreads());
  const double p_cpu = Median(pipeline_series.cpu_ms);
  std::printf("%-28s %12s %16s %14s %14s %10s %10s %10s\n", "method", "median ms", "ms/(MP*disp)", "peak RSS",
              "peak extra", "ratio", "cpu ms", "cpu ratio");
  std::printf("%-28s %12.2f %16.4f %14s %14s %10s %10.2f %10s\n", "pipeline", p_ms, p_ms / mpix_disp,
              FormatBytes(pipeline_series.peak_rss).c_str(), FormatBytes(pipeline_series.peak_extra).c_str(), "1.00",
              p_cpu, "1.00");
  for (const std::string& key : stage_order) {
    std::printf("  %-26s %12.2f %16s %14s %14s %10s %10.2f\n", key.c_str(), Median(stage_ms[key]), "", "", "", "",
                Median(stage_cpu_ms[key]));
  }
  if (!no_baseline) {
    for (const auto& [name, series] : {std::pair<const char*, const Series*>{"cv::StereoSGBM 3way", &three_way},
                                       {"cv::StereoSGBM hh", &hh}}) {
      const double ms = Median(series->ms);
      const double cpu = Median(series->cpu_ms);
      std::printf("%-28s %12.2f %16.4f %14s %14s %10.2f %10.2f %10.2f\n", name, ms, ms / mpix_disp,
                  FormatBytes(series->peak_rss).c_str(), FormatBytes(series->peak_extra).c_str(), p_ms / ms, cpu,
                  cpu > 0.0 ? p_cpu / cpu : 0.0);
    }
    std::printf("ratio = pipeline ms / baseline ms (> 1: the pipeline is slower); SGBM searched %d disparities\n"
                "cpu ms = process CPU time (user + system, all threads) of the run: steadier than wall time\n"
                "on a loaded machine (it includes worker threads briefly spinning between parallel loops)\n"
                "peak RSS = process VmHWM after the run (includes what earlier runs left resident);\n"
                "peak extra = that peak minus the RSS just before the run (for the pipeline: minus that RSS\n"
                "without the volume buffers it keeps for reuse, which count as its own)\n",
                sgbm_disparities);
  }
  return 0;
}

}  // namespace stereo::cli
