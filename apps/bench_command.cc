// stereo bench LEFT RIGHT -p SPEC: the pipeline against cv::StereoSGBM (3-way and full-DP "hh"),
// alternating runs in one process on the same pair and range.
#include <chrono>
#include <cstring>
#include <cstdio>
#include <fstream>
#include <map>

#include <opencv2/calib3d.hpp>

#include "cli_util.h"
#include "stereo/base/buffer_allocator.h"
#include "stereo/stages/builtin.h"
#include "commands.h"
#include "flags.h"
#include "stereo/aggregation/fused.h"
#include "stereo/core/cost_volume.h"
#include "stereo/core/io.h"
#include "stereo/base/parallel.h"
#include "stereo/core/registry.h"
#include "stereo/core/simd.h"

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

// Copy bandwidth of this machine with `threads` workers: GB/s counted as bytes read + written,
// best of 3 copies of a 128 MiB buffer (far beyond any cache).
double CopyBandwidthGbs() {
  const size_t bytes = size_t{128} << 20;
  std::vector<char> src(bytes, 1), dst(bytes, 0);
  const int pieces = 64;
  double best = 0.0;
  for (int rep = 0; rep < 3; ++rep) {
    const auto start = std::chrono::steady_clock::now();
    ParallelFor(0, pieces, 1, [&](int b, int e) {
      for (int i = b; i < e; ++i) {
        std::memcpy(dst.data() + bytes / pieces * i, src.data() + bytes / pieces * i, bytes / pieces);
      }
    });
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    best = std::max(best, 2.0 * bytes / s / 1e9);
  }
  return best;
}

}  // namespace

int RunBench(int argc, char** argv) {
  std::string left_path, right_path, spec_argument;
  std::optional<int> min_disp, max_disp;
  int runs = 5, threads = -1;
  bool json = false, no_baseline = false, no_fuse = false, no_staged = false;
  size_t max_memory = 0;
  FlagParser flags("bench", "LEFT RIGHT [-p SPEC] [flags]",
                   "Times a pipeline and OpenCV's cv::StereoSGBM (MODE_SGBM_3WAY and MODE_HH, block 5, P1/P2 =\n"
                   "8/32 * channels * 25, same range rounded up to a multiple of 16 as SGBM requires) on the same\n"
                   "pair, alternating runs. Prints median wall ms, ms per megapixel-disparity, peak RSS per\n"
                   "method (VmHWM, reset before each run via /proc/self/clear_refs), pipeline/baseline ratios,\n"
                   "and the median process CPU time of each method and stage with its ratio (compare those on\n"
                   "a busy machine, where wall times mostly measure the other load). When stages of the pipeline\n"
                   "run fused (census>sgm>wta), the staged chain is timed too, in the same alternation, with the\n"
                   "estimated DRAM traffic of both next to this machine's measured copy bandwidth, which is\n"
                   "printed for every pipeline (stages that stream a cost volume follow it).");
  flags.Positional("LEFT", &left_path, "left image");
  flags.Positional("RIGHT", &right_path, "right image");
  flags.String("-p", "--pipeline", &spec_argument, "SPEC", "pipeline spec, preset or file (default: sgm, else sad)");
  flags.OptionalInt("", "--min-disp", &min_disp, "smallest disparity (default: spec, else 0)");
  flags.OptionalInt("", "--max-disp", &max_disp, "exclusive disparity bound (default: spec, else 64)");
  flags.Int("", "--runs", &runs, "timed runs per method (after one warm-up run each), 1..1000");
  flags.Int("", "--threads", &threads, "worker threads for the pipeline and for OpenCV, -1 = all cores");
  flags.Bool("--json", &json, "print one JSON object instead of a table");
  flags.Bool("--no-baseline", &no_baseline, "time only the pipeline");
  flags.Bool("--no-fuse", &no_fuse, "time only the staged pipeline (no fused kernels)");
  flags.Bytes("--max-memory", &max_memory,
              "the pipeline's per-stage buffer budget (k/M/G suffixes, 0 = none); where the fused\n"
              "                          census>sgm>wta's one-pass state would exceed it, the kernel runs in bounded\n"
              "                          memory (same results). The staged comparison runs without it");
  flags.Bool("--no-staged", &no_staged,
             "with fused kernels, skip the staged comparison (large inputs: its volumes may not fit)");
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
  context.fuse = !no_fuse;
  context.max_memory_bytes = max_memory;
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

  Series pipeline_series, staged_series, three_way, hh;
  bool fused = false;   // whether the pipeline ran a fused kernel
  bool staged = false;  // whether the staged chain is timed too (fused, unless --no-staged)
  bool fused_census_sgm = false;
  Context staged_context = context;
  staged_context.fuse = false;
  staged_context.max_memory_bytes = 0;
  std::map<std::string, std::vector<double>> stage_ms, stage_cpu_ms;
  std::vector<std::string> stage_order;
  // `retained`: the pipeline's volume buffers kept for reuse from the previous run are its memory
  // too, so they do not count as "before" (stereo/base/buffer_allocator.h).
  auto time_it = [](Series* series, bool record, const std::function<void()>& body, bool retained = false) {
    ResetPeakRss();
    const size_t rss = CurrentRssBytes(), cached = retained ? static_cast<size_t>(GetBufferUsage().cached_bytes) : 0;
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
  auto run_pipeline = [&](const Context& c) {
    StereoFrame f;
    f.left = frame.left;
    f.right = frame.right;
    f.min_disparity = frame.min_disparity;
    f.max_disparity = frame.max_disparity;
    pipeline.Run(c, &f);
  };
  // Run 0 warms caches and allocates the reused buffers. The pipeline goes first, in a process that
  // holds no buffer of it yet: the peak it adds then is its whole memory, the fused kernel's state
  // included (later runs would count the staged chain's cached volumes against it).
  {
    ResetPeakRss();
    const size_t rss = CurrentRssBytes();
    run_pipeline(context);
    const size_t peak = PeakRssBytes();
    pipeline_series.peak_rss = peak;
    pipeline_series.peak_extra = peak > rss ? peak - rss : 0;
    for (const StageTiming& t : pipeline.timings()) {
      fused = fused || t.fused;
      fused_census_sgm = fused_census_sgm || t.name.rfind("census>sgm>wta", 0) == 0;  // also with a row stage (>lr_check)
    }
    staged = fused && !no_staged;
    if (staged) time_it(&staged_series, false, [&] { run_pipeline(staged_context); }, /*retained=*/true);
  }
  for (int run = 0; run <= runs; ++run) {
    const bool record = run > 0;
    if (run > 0) {
      if (staged) time_it(&staged_series, record, [&] { run_pipeline(staged_context); }, /*retained=*/true);
      // The fused run's memory is the first run's (above); without fusion the reuse-aware figure.
      Series memory = pipeline_series;
      time_it(&pipeline_series, record, [&] { run_pipeline(context); }, /*retained=*/true);
      if (fused) {
        pipeline_series.peak_rss = memory.peak_rss;
        pipeline_series.peak_extra = memory.peak_extra;
      }
    }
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

  // Measured after the runs, for every pipeline: the stages that stream a cost volume (cbca,
  // scanline, the staged chain) follow this machine's memory speed, which swings on shared VMs.
  const double copy_gbs = CopyBandwidthGbs();
  const double fused_bytes = aggregation::FusedDramBytes(frame.left.width(), frame.left.height(), frame.num_disparities());
  const double staged_bytes = aggregation::StagedDramBytes(frame.left.width(), frame.left.height(), frame.num_disparities());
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
    out += "}, \"fused\": " + std::string(fused ? "true" : "false") + ", \"simd\": \"" +
           SimdLevelName(ActiveSimd()) + "\", \"copy_gbs\": " + JsonNumber(copy_gbs);
    if (staged) {
      out += ", \"staged\": {\"median_ms\": " + JsonNumber(Median(staged_series.ms)) +
             ", \"median_cpu_ms\": " + JsonNumber(Median(staged_series.cpu_ms)) +
             ", \"peak_extra_bytes\": " + std::to_string(staged_series.peak_extra) + "}";
    }
    if (fused_census_sgm) {
      out += ", \"dram\": {\"fused_bytes\": " + JsonNumber(fused_bytes) + ", \"staged_bytes\": " +
             JsonNumber(staged_bytes) + ", \"copy_gbs\": " + JsonNumber(copy_gbs) + "}";
    }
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
  std::printf("pair      %dx%d, %d disparities [%d, %d), %d run(s), %d thread(s), kernels %s\n", frame.left.width(),
              frame.left.height(), frame.num_disparities(), frame.min_disparity, frame.max_disparity, runs,
              NumThreads(), SimdLevelName(ActiveSimd()));
  const double p_cpu = Median(pipeline_series.cpu_ms);
  std::printf("%-28s %12s %16s %14s %14s %10s %10s %10s\n", "method", "median ms", "ms/(MP*disp)", "peak RSS",
              "peak extra", "ratio", "cpu ms", "cpu ratio");
  std::printf("%-28s %12.2f %16.4f %14s %14s %10s %10.2f %10s\n", fused ? "pipeline (fused)" : "pipeline", p_ms,
              p_ms / mpix_disp, FormatBytes(pipeline_series.peak_rss).c_str(),
              FormatBytes(pipeline_series.peak_extra).c_str(), "1.00", p_cpu, "1.00");
  for (const std::string& key : stage_order) {
    std::printf("  %-26s %12.2f %16s %14s %14s %10s %10.2f\n", key.c_str(), Median(stage_ms[key]), "", "", "", "",
                Median(stage_cpu_ms[key]));
  }
  if (staged) {
    const double ms = Median(staged_series.ms), cpu = Median(staged_series.cpu_ms);
    std::printf("%-28s %12.2f %16.4f %14s %14s %10.2f %10.2f %10.2f\n", "pipeline (staged, --no-fuse)", ms,
                ms / mpix_disp, FormatBytes(staged_series.peak_rss).c_str(),
                FormatBytes(staged_series.peak_extra).c_str(), p_ms / ms, cpu, cpu > 0.0 ? p_cpu / cpu : 0.0);
  }
  if (fused_census_sgm) {
    std::printf("DRAM      census>sgm>wta moves ~%.0f MB fused (%.1f GB/s achieved over the whole pipeline), ~%.0f MB\n",
                fused_bytes / 1e6, fused_bytes / (p_ms * 1e6), staged_bytes / 1e6);
    if (staged) {
      std::printf("          staged (%.1f GB/s)", staged_bytes / (Median(staged_series.ms) * 1e6));
    } else {
      std::printf("          staged (not timed)");
    }
    std::printf("; this machine copies at %.1f GB/s (read + write, %d thread(s))\n", copy_gbs, NumThreads());
  } else {
    std::printf("bandwidth this machine copies at %.1f GB/s (read + write, %d thread(s), after the runs)\n", copy_gbs,
                NumThreads());
  }
  if (!no_baseline) {
    for (const auto& [name, series] : {std::pair<const char*, const Series*>{"cv::StereoSGBM 3way", &three_way},
                                       {"cv::StereoSGBM hh", &hh}}) {
      const double ms = Median(series->ms);
      const double cpu = Median(series->cpu_ms);
      std::printf("%-28s %12.2f %16.4f %14s %14s %10.2f %10.2f %10.2f\n", name, ms, ms / mpix_disp,
                  FormatBytes(series->peak_rss).c_str(), FormatBytes(series->peak_extra).c_str(), p_ms / ms, cpu,
                  cpu > 0.0 ? p_cpu / cpu : 0.0);
      if (staged) {
        std::printf("  %-26s %12s fused %.2fx faster, staged %.2fx faster\n", "speed-up vs this", "",
                    ms / p_ms, ms / Median(staged_series.ms));
      } else if (fused) {
        std::printf("  %-26s %12s fused %.2fx faster\n", "speed-up vs this", "", ms / p_ms);
      }
    }
    if (fused && hh.peak_extra > 0) {
      std::printf("memory    pipeline peak extra %s = %.0f %% of MODE_HH's %s\n",
                  FormatBytes(pipeline_series.peak_extra).c_str(),
                  100.0 * static_cast<double>(pipeline_series.peak_extra) / static_cast<double>(hh.peak_extra),
                  FormatBytes(hh.peak_extra).c_str());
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
