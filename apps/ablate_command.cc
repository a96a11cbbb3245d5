// stereo ablate CONFIG.yaml: variants x perturbations x scenes -> paper-style tables, with a
// content-hash cache of finished cells, shards and merging (apps/ablate/).
#include <unistd.h>

#include <chrono>
#include <cstdio>

#include "cli_util.h"
#include "commands.h"
#include "flags.h"
#include "stereo/ablate/ablate.h"
#include "stereo/base/atomic_write.h"
#include "stereo/core/io.h"
#include "stereo/stages/builtin.h"

namespace stereo::cli {
namespace {

void ParseShardText(const std::string& text, int* index, int* count) {
  const size_t slash = text.find('/');
  std::string error;
  if (slash == std::string::npos || !ParseIntOption(text.substr(0, slash), index, &error) ||
      !ParseIntOption(text.substr(slash + 1), count, &error) || *count < 1 || *index < 0 || *index >= *count) {
    throw UsageError("--shard: expected i/n with 0 <= i < n (e.g. 0/4), got '" + text + "'");
  }
}

}  // namespace

int RunAblate(int argc, char** argv) {
  std::string config_path, cache_dir = ".stereo-ablate-cache", shard_text, merge_text, results_path, report_dir;
  bool csv = false, json = false, no_cache = false, no_timing = false;
  int threads = -1;
  size_t max_memory = 0;
  FlagParser flags("ablate", "CONFIG.yaml [flags] | --merge FILE[,FILE...]",
                   "Runs every variant of the config (pipelines or presets, with sweeps over stage options)\n"
                   "under every perturbation of the right image on every scene of its datasets, and prints\n"
                   "paper-style tables: rows = variants, columns = EPE, bad-1, bad-2, bad-3, D1-all, time_s and\n"
                   "peak_MiB per dataset (means over its scenes), then the mean over datasets. Finished cells are\n"
                   "cached under --cache by a content hash of spec, weights files, perturbation and scene files,\n"
                   "so a re-run skips them. Config format: apps/ablate/include/stereo/ablate/ablate.h.");
  flags.Positional("CONFIG", &config_path, "ablation config (.yaml/.yml or .json)", false);
  flags.Bool("--csv", &csv, "print CSV (dataset,row,metric,value) instead of markdown");
  flags.Bool("--json", &json, "print JSON (rows, cells, summary) instead of markdown");
  flags.String("", "--cache", &cache_dir, "DIR", "cell cache folder");
  flags.Bool("--no-cache", &no_cache, "neither read nor write the cache (run every cell)");
  flags.Bool("--no-timing", &no_timing, "leave out time_s and peak_MiB (tables then depend on the results only)");
  flags.String("", "--shard", &shard_text, "i/n", "run only the cells whose grid index % n == i");
  flags.String("", "--results", &results_path, "FILE.json", "also write the results (JSON) here, for --merge");
  flags.String("", "--merge", &merge_text, "FILE[,FILE...]", "combine results files of shards into one table; no run");
  flags.String("", "--report", &report_dir, "DIR",
               "write DIR/index.html: the tables and per scene every row's disparity and error map");
  flags.Int("", "--threads", &threads, "worker threads, -1 = all cores");
  flags.Bytes("--max-memory", &max_memory, "per-stage buffer budget (k/M/G suffixes); 0 = no limit");
  if (!flags.Parse(argc, argv)) return 0;
  if (csv && json) throw UsageError("--csv and --json exclude each other");
  const ablate::TableFormat format = csv ? ablate::TableFormat::kCsv : json ? ablate::TableFormat::kJson
                                                                         : ablate::TableFormat::kMarkdown;
  if (!results_path.empty()) CheckOutputPath(results_path, {".json"}, "--results");
  ablate::AblateRun run;
  if (!merge_text.empty()) {
    if (!config_path.empty() || !shard_text.empty()) throw UsageError("--merge takes no CONFIG and no --shard");
    if (!report_dir.empty()) throw UsageError("--report needs a run (the images are not in results files)");
    std::vector<ablate::AblateRun> runs;
    for (const std::string& file : SplitTopLevel(merge_text, ',')) {
      if (file.empty()) throw UsageError("--merge: empty file name in '" + merge_text + "'");
      runs.push_back(ablate::ReadAblationResults(file));
    }
    run = ablate::MergeAblations(runs);
  } else {
    if (config_path.empty()) throw UsageError("stereo ablate: CONFIG is required (or --merge FILES)");
    RegisterBuiltinStages();
    const ablate::AblateConfig config = ablate::LoadAblateConfig(config_path);
    ablate::AblateOptions options;
    options.cache_dir = no_cache ? "" : cache_dir;
    if (!shard_text.empty()) ParseShardText(shard_text, &options.shard_index, &options.shard_count);
    options.num_threads = threads;
    options.max_memory_bytes = max_memory;
    options.keep_images = !report_dir.empty();
    const bool tty = isatty(fileno(stderr)) != 0;
    size_t hits = 0;
    options.progress = [&](size_t done, size_t total, const ablate::CellResult& cell) {
      hits += cell.from_cache;
      if (tty) {
        const int width = 30;
        const int filled = total ? static_cast<int>(width * done / total) : width;
        std::fprintf(stderr, "\r[%s%s] %zu/%zu (%zu cached)  %-50.50s", std::string(filled, '#').c_str(),
                     std::string(width - filled, ' ').c_str(), done, total, hits, (cell.row + " " + cell.scene).c_str());
        if (done == total) std::fputc('\n', stderr);
      } else {
        std::fprintf(stderr, "[%zu/%zu] %s %s %s\n", done, total, cell.row.c_str(), cell.scene.c_str(),
                     cell.from_cache ? "(cached)" : "");
      }
      std::fflush(stderr);
    };
    run = ablate::RunAblation(config, options);
    if (!report_dir.empty()) ablate::WriteReport(run, report_dir);
  }
  if (!results_path.empty()) io::WriteFileAtomic(results_path, ablate::RenderAblation(run, ablate::TableFormat::kJson, !no_timing));
  std::fputs(ablate::RenderAblation(run, format, !no_timing).c_str(), stdout);
  return 0;
}

}  // namespace stereo::cli
