// Running an ablation grid with the content-hash cell cache (see ablate.h).
#include <sys/stat.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <set>
#include <sstream>

#include "ablate_internal.h"
#include "sampling_figure.h"
#include "stereo/ablate/ablate.h"
#include "stereo/base/atomic_write.h"
#include "stereo/base/error.h"
#include "stereo/core/io.h"
#include "stereo/core/metrics.h"
#include "stereo/core/pipeline.h"
#include "stereo/core/registry.h"
#include "stereo/datasets/dataset.h"

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

namespace stereo::ablate {
namespace {

constexpr const char* kCacheVersion = "stereo-ablate-cell-v1";

std::string ReadBytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw IoError("cannot read '" + path + "'");
  std::ostringstream buffer;
  buffer << in.rdbuf();
  return buffer.str();
}

// Hash of the scene's files: a changed image or GT gives new keys.
std::string SceneHash(const datasets::SceneRef& ref) {
  std::string all = ref.name + "\n";
  for (const std::string* file : {&ref.left, &ref.right, &ref.ground_truth, &ref.nonoccluded_mask,
                                  &ref.evaluation_mask, &ref.calib}) {
    all += (file->empty() ? std::string("-") : HashHex(ReadBytes(*file))) + "\n";
  }
  return HashHex(all);
}

// Spec text plus the bytes of every weights=FILE it names.
std::string SpecHash(const PipelineSpec& spec) {
  std::string all = spec.ToString() + "\n";
  for (const StageSpec& stage : spec.stages) {
    for (const auto& kv : stage.options) {
      if (kv.first == "weights") all += kv.second + "=" + HashHex(ReadBytes(kv.second)) + "\n";
    }
  }
  return HashHex(all);
}

size_t ProcStatusKiB(const char* field) {
  std::ifstream in("/proc/self/status");
  std::string line;
  const std::string prefix = std::string(field) + ":";
  while (std::getline(in, line)) {
    if (line.compare(0, prefix.size(), prefix) == 0) return std::strtoull(line.c_str() + prefix.size(), nullptr, 10);
  }
  return 0;
}

void ResetPeakRss() {
  std::ofstream clear("/proc/self/clear_refs");
  if (clear) clear << "5";
}

bool FileExists(const std::string& path) {
  struct stat info {};
  return stat(path.c_str(), &info) == 0;
}

void MakeDirs(const std::string& path) {
  std::string partial;
  std::stringstream parts(path);
  std::string piece;
  if (!path.empty() && path[0] == '/') partial = "/";
  while (std::getline(parts, piece, '/')) {
    if (piece.empty()) continue;
    partial += piece + "/";
    if (!FileExists(partial) && mkdir(partial.c_str(), 0777) != 0 && !FileExists(partial)) {
      throw IoError("cannot create the cache folder '" + partial + "'");
    }
  }
}

void Score(const datasets::Scene& scene, const DisparityMap& estimate, CellResult* cell) {
  using datasets::DatasetKind;
  metrics::EvaluationMasks masks;
  masks.nonoccluded = scene.nonoccluded;
  masks.object_map = scene.object_map;
  metrics::MetricsOptions options;
  const DatasetKind kind = scene.ref.kind;
  const bool kitti = kind == DatasetKind::kKitti2012 || kind == DatasetKind::kKitti2015;
  const bool sceneflow = kind == DatasetKind::kSceneFlow;
  options.semantics = kitti ? metrics::Semantics::kKitti
                      : sceneflow ? metrics::Semantics::kPlain
                                  : metrics::Semantics::kMiddlebury;
  options.bad_thresholds = {1.0f, 2.0f, 3.0f};
  const metrics::SceneMetrics m = metrics::Evaluate(estimate, scene.ground_truth, masks, options);
  cell->epe = m.all.epe;
  cell->bad1 = m.all.bad.size() > 0 ? m.all.bad[0] : NAN;
  cell->bad2 = m.all.bad.size() > 1 ? m.all.bad[1] : NAN;
  cell->bad3 = m.all.bad.size() > 2 ? m.all.bad[2] : NAN;
  cell->d1 = m.all.d1;
}

std::string Png(const cv::Mat& image) {
  cv::Mat small = image;
  if (image.cols > 400) {
    cv::resize(image, small, cv::Size(400, std::max(1, image.rows * 400 / image.cols)), 0, 0, cv::INTER_AREA);
  }
  std::vector<uchar> bytes;
  cv::imencode(".png", small, bytes);
  return std::string(bytes.begin(), bytes.end());
}

void MakeImages(const datasets::Scene& scene, const StereoFrame& frame, CellResult* cell) {
  cell->disparity_png = Png(io::ColorizeDisparity(frame.disparity, static_cast<float>(frame.min_disparity),
                                                  static_cast<float>(frame.max_disparity)));
  cell->error_png = Png(io::ErrorMap(frame.disparity, scene.ground_truth, 2.0f));
  cv::Mat left8;
  scene.left.pixels.convertTo(left8, scene.left.channels() == 3 ? CV_8UC3 : CV_8UC1);
  cell->left_png = Png(left8);
  if (!frame.sampling.empty()) cell->sampling_png = Png(internal::DrawSamplingFigure(scene.left, frame.sampling));
}

}  // namespace

std::string HashHex(const std::string& bytes) {
  uint64_t h = 14695981039346656037ull;
  for (unsigned char c : bytes) {
    h ^= c;
    h *= 1099511628211ull;
  }
  char buffer[17];
  std::snprintf(buffer, sizeof(buffer), "%016llx", static_cast<unsigned long long>(h));
  return buffer;
}

bool AblateOptions::IsValid(std::string* error) const {
  if (shard_count < 1 || shard_index < 0 || shard_index >= shard_count) {
    *error = "shard " + std::to_string(shard_index) + "/" + std::to_string(shard_count) +
             " is invalid: expected i/n with 0 <= i < n";
    return false;
  }
  return true;
}

AblateRun RunAblation(const AblateConfig& config, const AblateOptions& options) {
  std::string error;
  if (!options.IsValid(&error)) throw InvalidArgument("ablate: " + error);
  if (config.variants.empty()) throw InvalidArgument("ablate: the config has no variants");
  std::vector<Pipeline> pipelines;
  for (const Variant& v : config.variants) pipelines.push_back(BuildPipeline(v.spec, StageRegistry::Global()));
  std::vector<datasets::SceneRef> scenes;
  std::set<std::string> seen;
  for (const std::string& root : config.data_roots) {
    for (datasets::SceneRef& ref : datasets::DiscoverScenes(root)) {
      if (seen.insert(ref.name).second) scenes.push_back(std::move(ref));
    }
  }
  std::sort(scenes.begin(), scenes.end(),
            [](const datasets::SceneRef& a, const datasets::SceneRef& b) { return a.name < b.name; });
  AblateRun run;
  const bool several = config.perturbations.size() > 1;
  for (const Variant& v : config.variants) {
    for (const Perturbation& p : config.perturbations) run.rows.push_back(several ? v.label + " @ " + p.label : v.label);
  }
  const size_t per_scene = run.rows.size();
  size_t total = 0;
  for (size_t i = 0; i < scenes.size() * per_scene; ++i) total += static_cast<int>(i % options.shard_count) == options.shard_index;
  if (!options.cache_dir.empty()) MakeDirs(options.cache_dir);
  std::vector<std::string> spec_hashes;
  for (const Variant& v : config.variants) {
    try {
      spec_hashes.push_back(SpecHash(v.spec));
    } catch (const IoError& e) {
      throw IoError("ablate: variant '" + v.label + "': " + e.what() + "; learned variants need trained weights");
    }
  }
  const std::string range = (config.min_disparity ? std::to_string(*config.min_disparity) : "-") + "," +
                            (config.max_disparity ? std::to_string(*config.max_disparity) : "-");
  Context context;
  context.num_threads = options.num_threads;
  context.max_memory_bytes = options.max_memory_bytes;
  context.keep_sampling = options.keep_images;  // CSR / DSR neighbours for the report's Figure 5
  size_t done = 0;
  for (size_t s = 0; s < scenes.size(); ++s) {
    const datasets::SceneRef& ref = scenes[s];
    std::vector<size_t> mine;
    for (size_t c = 0; c < per_scene; ++c) {
      if (static_cast<int>((s * per_scene + c) % options.shard_count) == options.shard_index) mine.push_back(c);
    }
    if (mine.empty()) continue;
    const std::string scene_hash = SceneHash(ref);
    std::optional<datasets::Scene> scene;
    for (size_t c : mine) {
      const size_t vi = c / config.perturbations.size(), pi = c % config.perturbations.size();
      const Perturbation& perturbation = config.perturbations[pi];
      CellResult cell;
      cell.row = run.rows[c];
      cell.dataset = ref.dataset;
      cell.scene = ref.name;
      cell.key = HashHex(std::string(kCacheVersion) + "\n" + spec_hashes[vi] + "\n" + scene_hash + "\n" +
                         perturbation.label + "\n" + range);
      const std::string cache_file = options.cache_dir.empty() ? "" : options.cache_dir + "/" + cell.key + ".json";
      const std::string image_base = cache_file.empty() ? "" : options.cache_dir + "/" + cell.key;
      const bool images_cached = !options.keep_images ||
                                 (FileExists(image_base + ".disp.png") && FileExists(image_base + ".err.png") &&
                                  FileExists(image_base + ".left.png"));
      if (!cache_file.empty() && FileExists(cache_file) && images_cached) {
        CellResult cached = internal::ReadCellFile(cache_file);
        cached.row = cell.row;  // the label is not part of the key
        cached.from_cache = true;
        if (options.keep_images) {
          cached.disparity_png = ReadBytes(image_base + ".disp.png");
          cached.error_png = ReadBytes(image_base + ".err.png");
          cached.left_png = ReadBytes(image_base + ".left.png");
          if (FileExists(image_base + ".nbr.png")) cached.sampling_png = ReadBytes(image_base + ".nbr.png");
        }
        cell = cached;
      } else {
        if (!scene) scene = datasets::LoadScene(ref);
        if (scene->ground_truth.empty()) {
          throw InvalidArgument("ablate: scene '" + ref.name + "' has no ground truth; ablations need scored scenes");
        }
        StereoFrame frame = datasets::MakeFrame(*scene);
        if (config.min_disparity) frame.min_disparity = *config.min_disparity;
        if (config.max_disparity) frame.max_disparity = *config.max_disparity;
        frame.right = Perturb(frame.right, perturbation, std::stoull(HashHex(ref.name), nullptr, 16));
        try {
          ResetPeakRss();
          const size_t rss_before = ProcStatusKiB("VmRSS");
          const auto start = std::chrono::steady_clock::now();
          pipelines[vi].Run(context, &frame);
          cell.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
          const size_t peak = ProcStatusKiB("VmHWM");
          cell.peak_mib = peak > rss_before ? static_cast<double>(peak - rss_before) / 1024.0 : 0.0;
          if (frame.disparity.empty()) throw Error("the pipeline left no disparity map");
          Score(*scene, frame.disparity, &cell);
        } catch (const Error& e) {
          throw Error("scene '" + ref.name + "', variant '" + cell.row + "': " + e.what());
        }
        if (options.keep_images) MakeImages(*scene, frame, &cell);
        if (!cache_file.empty()) {
          if (options.keep_images) {
            io::WriteFileAtomic(image_base + ".disp.png", cell.disparity_png);
            io::WriteFileAtomic(image_base + ".err.png", cell.error_png);
            io::WriteFileAtomic(image_base + ".left.png", cell.left_png);
            if (!cell.sampling_png.empty()) io::WriteFileAtomic(image_base + ".nbr.png", cell.sampling_png);
          }
          io::WriteFileAtomic(cache_file, internal::CellJson(cell, true) + "\n");
        }
      }
      run.cells.push_back(cell);
      ++done;
      if (options.progress) options.progress(done, total, cell);
    }
  }
  internal::SortCells(&run);
  return run;
}

}  // namespace stereo::ablate
