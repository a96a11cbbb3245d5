// stereo eval: pipelines x scenes -> metric tables; shards, merging and resume (the engine: stereo::eval, datasets/eval/).
#include <chrono>
#include <cstdio>
#include <iostream>

#include <sys/stat.h>
#include <unistd.h>

#include "cli_util.h"
#include "commands.h"
#include "flags.h"
#include "stereo/base/atomic_write.h"
#include "stereo/core/io.h"
#include "stereo/eval/eval.h"
#include "stereo/stages/builtin.h"

namespace stereo::cli {
namespace {

void ParseShard(const std::string& text, int* index, int* count) {
  const size_t slash = text.find('/');
  std::string error;
  if (slash == std::string::npos || !ParseIntOption(text.substr(0, slash), index, &error) ||
      !ParseIntOption(text.substr(slash + 1), count, &error) || *count < 1 || *index < 0 || *index >= *count) {
    throw UsageError("--shard: expected i/n with 0 <= i < n (e.g. 0/4), got '" + text + "'");
  }
}

bool FileExists(const std::string& path) {
  struct stat info {};
  return stat(path.c_str(), &info) == 0;
}

std::string Duration(double seconds) {
  char buffer[32];
  const int s = static_cast<int>(seconds + 0.5);
  if (s >= 3600) std::snprintf(buffer, sizeof(buffer), "%dh%02dm", s / 3600, s / 60 % 60);
  else std::snprintf(buffer, sizeof(buffer), "%dm%02ds", s / 60, s % 60);
  return buffer;
}

}  // namespace

int RunEval(int argc, char** argv) {
  std::string data, specs_text, out_dir, shard_text, merge_text, results_path, weights;
  std::optional<int> min_disp, max_disp;
  bool csv = false, json = false;
  int threads = -1;
  bool no_fuse = false;
  size_t max_memory = 0;
  FlagParser flags("eval", "--data DIR[,DIR...] [-p SPEC[,SPEC...]] [flags]",
                   "Runs every pipeline on every scene found under the data folders (a scene, a dataset or a tree\n"
                   "such as a whole data folder), scores each with the metrics of its benchmark and prints a\n"
                   "per-scene table and a per-dataset summary (mean over scenes):\n"
                   "  Middlebury: bad2.0_noc, bad2.0_all, avgerr, rms, invalid (2014: full-resolution pixels)\n"
                   "  KITTI 2012: Out2..Out5 _noc/_all, Avg_noc, Avg_all, density, D1_all\n"
                   "  KITTI 2015: D1_all, D1_noc, D1_bg, D1_fg, EPE, density\n"
                   "  ETH3D: bad1.0_noc, bad1.0_all, EPE                         SceneFlow: EPE, bad1, bad3, invalid\n"
                   "plus time_s per scene. Progress goes to stderr (a bar on a terminal, else one line per scene).");
  flags.String("", "--data", &data, "DIR[,DIR...]", "data folders, comma-separated");
  flags.String("-p", "--pipeline", &specs_text, "SPEC[,SPEC...]",
               "pipelines, separated by commas outside parentheses (default: sgm, else sad)");
  flags.OptionalInt("", "--min-disp", &min_disp, "override every scene's smallest disparity (default: the dataset's)");
  flags.OptionalInt("", "--max-disp", &max_disp, "override every scene's exclusive disparity bound (default: the dataset's)");
  flags.Bool("--csv", &csv, "print CSV (table,dataset,pipeline,scene,metric,value) instead of markdown");
  flags.Bool("--json", &json, "print JSON (the results document plus a summary) instead of markdown");
  flags.String("", "--out", &out_dir, "DIR",
               "save disparities in submission layouts under DIR/<pipeline>/: Middlebury\n"
               "                          <scene>/disp0<pipeline>.pfm + time<pipeline>.txt, KITTI 2015 disp_0/<frame>.png,\n"
               "                          KITTI 2012 kitti2012/disp_0/<frame>.png, ETH3D low_res_two_view/<scene>.pfm + .txt,\n"
               "                          SceneFlow sceneflow/<scene>.pfm");
  flags.String("", "--shard", &shard_text, "i/n", "evaluate only the scenes whose index (in sorted order) % n == i");
  flags.String("", "--merge", &merge_text, "FILE[,FILE...]", "combine results files (from --results) into one table; no run");
  flags.String("", "--results", &results_path, "FILE.json",
               "write the results here (after every scene); if it exists, scenes already in it are skipped (resume)");
  flags.Int("", "--threads", &threads, "worker threads, -1 = all cores");
  flags.Bytes("--max-memory", &max_memory, "per-stage buffer budget (k/M/G suffixes); 0 = no limit");
  flags.String("", "--weights", &weights, "FILE", "weights file for learned stages");
  flags.Bool("--no-fuse", &no_fuse, "run every stage on its own (no fused kernels; same results, slower)");
  if (!flags.Parse(argc, argv)) return 0;
  if (flags.Given("--pipeline") && specs_text.empty()) {
    throw UsageError("-p: empty pipeline; omit -p for the default (" + DefaultPresetName() + ") or see `stereo presets`");
  }
  threads = CheckThreads(threads, false);
  if (csv && json) throw UsageError("--csv and --json exclude each other");
  const eval::TableFormat format = csv ? eval::TableFormat::kCsv : json ? eval::TableFormat::kJson
                                                                       : eval::TableFormat::kMarkdown;
  if (!results_path.empty()) CheckOutputPath(results_path, {".json"}, "--results");

  if (!merge_text.empty()) {
    if (!data.empty() || !shard_text.empty()) throw UsageError("--merge combines results files; it takes no --data or --shard");
    std::vector<eval::EvalRun> runs;
    for (const std::string& file : SplitTopLevel(merge_text, ',')) {
      if (file.empty()) throw UsageError("--merge: empty file name in '" + merge_text + "'");
      runs.push_back(eval::ReadResultsFile(file));
    }
    const eval::EvalRun merged = eval::MergeRuns(runs);
    if (!results_path.empty()) io::WriteFileAtomic(results_path, eval::ResultsToJson(merged));
    std::fputs(eval::RenderTables(merged, format).c_str(), stdout);
    return 0;
  }

  if (data.empty()) throw UsageError("stereo eval: --data DIR is required (or --merge FILES)");
  eval::EvalOptions options;
  for (const std::string& dir : SplitTopLevel(data, ',')) {
    if (dir.empty()) throw UsageError("--data: empty folder name in '" + data + "'");
    options.data_roots.push_back(dir);
  }
  RegisterBuiltinStages();
  if (specs_text.empty()) {
    options.pipelines.push_back(ResolveSpecArgument(""));
  } else {
    for (const std::string& piece : SplitTopLevel(specs_text, ',')) {
      if (piece.empty()) throw UsageError("-p: empty pipeline in '" + specs_text + "'");
      options.pipelines.push_back(ResolveSpecArgument(piece));
    }
  }
  options.min_disparity = min_disp;
  options.max_disparity = max_disp;
  if (!shard_text.empty()) ParseShard(shard_text, &options.shard_index, &options.shard_count);
  options.num_threads = threads;
  options.max_memory_bytes = max_memory;
  options.weights_path = weights;
  options.fuse = !no_fuse;
  if (!weights.empty()) {
    CheckWeightsFile(weights);
    // --weights goes to every pipeline with a learned stage; classical ones are left alone.
    int filled = 0;
    for (PipelineSpec& spec : options.pipelines) {
      if (CountLearnedStages(spec, StageRegistry::Global()) == 0) continue;
      spec = ApplyWeightsOption(spec, weights, StageRegistry::Global());
      ++filled;
    }
    if (filled == 0) throw UsageError("--weights: none of the pipelines has a learned stage (e.g. lac_gwcnet)");
  }
  if (!out_dir.empty()) {
    // Checked, not created: the engine creates it with the first submission file, so a run
    // that fails before writing anything leaves no empty folder behind.
    CheckCreatableDirectory(out_dir, "--out");
    options.out_dir = out_dir;
  }
  if (!results_path.empty() && FileExists(results_path)) {
    options.previous = eval::ReadResultsFile(results_path);
    const eval::PreviousResults previous = eval::CheckPrevious(options);
    if (previous.stale > 0) {
      std::fprintf(stderr,
                   "note: %zu result(s) in '%s' were made with another spec, other weights or another range; "
                   "running them again\n",
                   previous.stale, results_path.c_str());
    }
    options.previous = previous.usable;
  }

  // Progress and partial results after every scene.
  const bool tty = isatty(fileno(stderr)) != 0;
  const auto start = std::chrono::steady_clock::now();
  eval::EvalRun so_far;
  so_far.weights_hash = eval::RunWeightsHash(options);
  for (const PipelineSpec& p : options.pipelines) {
    so_far.pipelines.push_back(p.name);
    so_far.specs.push_back(p.ToString());
  }
  auto on_result = [&](size_t done, size_t total, const eval::SceneResult& r) {
    const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    const double eta = done > 0 ? elapsed / static_cast<double>(done) * static_cast<double>(total - done) : 0.0;
    if (tty) {
      const int width = 30;
      const int filled = total ? static_cast<int>(width * done / total) : width;
      std::fprintf(stderr, "\r[%s%s] %zu/%zu  elapsed %s  ETA %s  %-40.40s", std::string(filled, '#').c_str(),
                   std::string(width - filled, ' ').c_str(), done, total, Duration(elapsed).c_str(),
                   Duration(eta).c_str(), r.scene.c_str());
      if (done == total) std::fputc('\n', stderr);
    } else {
      std::fprintf(stderr, "[%zu/%zu] %s %s %.2f s (ETA %s)\n", done, total, r.pipeline.c_str(), r.scene.c_str(),
                   r.seconds, Duration(eta).c_str());
    }
    std::fflush(stderr);
    if (!results_path.empty()) {
      so_far.results.push_back(r);
      io::WriteFileAtomic(results_path, eval::ResultsToJson(eval::MergeRuns({options.previous, so_far})));
    }
  };
  const eval::EvalRun run = eval::RunEvaluation(options, on_result);
  if (!results_path.empty()) {
    io::WriteFileAtomic(results_path, eval::ResultsToJson(eval::MergeRuns({options.previous, run})));
  }
  std::fputs(eval::RenderTables(run, format).c_str(), stdout);
  return 0;
}

}  // namespace stereo::cli
