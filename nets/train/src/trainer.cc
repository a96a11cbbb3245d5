#include "stereo/base/atomic_write.h"
#include "stereo/nn/train/trainer.h"

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "stereo/base/error.h"
#include "stereo/core/io.h"
#include "stereo/nn/autograd.h"
#include "stereo/nn/optim.h"
#include "stereo/nn/safetensors.h"
#include "stereo/nn/train/data.h"
#include "stereo/nn/train/trainable.h"

namespace stereo::nn::train {
namespace {
// True on every rank when any rank's flag is set (one gathered value per rank and step).
bool AnyRankInterrupted(const std::atomic<bool>& flag, Communicator* comm) {
  std::vector<double> all;
  comm->AllGather(std::vector<double>{flag.load() ? 1.0 : 0.0}, &all);
  for (double v : all) if (v != 0.0) return true;
  return false;
}


constexpr const char* kCheckpointFormat = "stereo-train-1";
constexpr const char* kCsvHeader = "iteration,epoch,lr,loss,epe,d1,iter_per_s,val_epe,val_bad1,val_bad3,val_d1";

uint64_t Fnv(const std::string& s, uint64_t h = 1469598103934665603ull) {
  for (unsigned char c : s) h = (h ^ c) * 1099511628211ull;
  return h;
}

std::string Hex(uint64_t v) {
  char b[20];
  std::snprintf(b, sizeof(b), "%016llx", static_cast<unsigned long long>(v));
  return b;
}

double LrAt(const TrainConfig& c, int64_t epoch) {
  const int e = static_cast<int>(std::min<int64_t>(epoch, 1 << 30));
  if (c.schedule == "step") return StepLr(c.lr, c.step_size, c.gamma).LrAt(e);
  if (c.schedule == "multistep") return MultiStepLr(c.lr, c.milestones, c.gamma).LrAt(e);
  return c.lr;
}

std::string Duration(double s) {
  if (!std::isfinite(s) || s < 0) return "?";
  char b[32];
  const long t = static_cast<long>(s + 0.5);
  if (t >= 3600) std::snprintf(b, sizeof(b), "%ldh%02ldm", t / 3600, (t / 60) % 60);
  else if (t >= 60) std::snprintf(b, sizeof(b), "%ldm%02lds", t / 60, t % 60);
  else std::snprintf(b, sizeof(b), "%lds", t);
  return b;
}

// Per-step statistics of one micro-batch: loss, |error| sum, D1 count, valid pixels.
struct MicroStats {
  double loss = 0, abs_sum = 0, d1 = 0, valid = 0;
};

void Accumulate(const Tensor& pred, const Tensor& gt, int max_disp, ValidationMetrics* m, MicroStats* s) {
  const float* p = pred.data<float>();
  const float* g = gt.data<float>();
  for (int64_t i = 0; i < gt.numel(); ++i) {
    if (!(g[i] > 0.0f && g[i] < static_cast<float>(max_disp))) continue;
    const double e = std::fabs(static_cast<double>(p[i]) - g[i]);
    const bool d1 = e > 3.0 && e > 0.05 * g[i];
    if (m != nullptr) {
      m->epe += e;
      m->bad1 += e > 1.0;
      m->bad3 += e > 3.0;
      m->d1 += d1;
      ++m->pixels;
    }
    if (s != nullptr) {
      s->abs_sum += e;
      s->d1 += d1;
      s->valid += 1;
    }
  }
}

ValidationMetrics Validate(Trainable* model, PairSet* pairs, int w, int h) {
  ValidationMetrics m;
  model->module().Eval();
  {
    NoGradGuard guard;
    for (size_t i = 0; i < pairs->size(); ++i) {
      const Batch b = MakeCentreCrop(pairs, i, w, h);
      Accumulate(model->Predict(b), b.gt, model->max_disparity(), &m, nullptr);
    }
  }
  model->module().Train();
  if (m.pixels > 0) {
    m.epe /= m.pixels;
    m.bad1 *= 100.0 / m.pixels;
    m.bad3 *= 100.0 / m.pixels;
    m.d1 *= 100.0 / m.pixels;
  }
  return m;
}

std::string Num(double v) {
  char b[32];
  std::snprintf(b, sizeof(b), "%.6g", v);
  return b;
}

// The log rows kept when resuming: those up to the checkpoint's iteration.
std::vector<std::string> KeptRows(const std::string& csv, int64_t upto) {
  std::vector<std::string> rows;
  std::ifstream in(csv);
  std::string line;
  if (!std::getline(in, line) || line != kCsvHeader) return rows;
  while (std::getline(in, line)) {
    const long long it = std::atoll(line.c_str());
    if (!line.empty() && it >= 0 && it <= upto) rows.push_back(line);
  }
  return rows;
}

}  // namespace

TrainResult RunTraining(const TrainConfig& config, const TrainOptions& options, Communicator* comm) {
  std::string error;
  if (!config.IsValid(&error)) throw InvalidArgument("training config: " + error);
  const int P = comm->size(), rank = comm->rank();
  const bool main = rank == 0;
  std::unique_ptr<Trainable> model = TrainableRegistry::Global().Create(config.model, config, config.seed);
  PairSet train_pairs(config.train_data, config.crop_width, config.crop_height);
  std::unique_ptr<PairSet> val_pairs;
  if (!config.val_data.empty()) {
    val_pairs = std::make_unique<PairSet>(config.val_data, config.val_crop_width, config.val_crop_height);
  }
  const int B = config.batch_size, A = config.accumulation, M = A * P;
  const int64_t G = static_cast<int64_t>(B) * M;
  const int64_t N = static_cast<int64_t>(train_pairs.size());
  const int64_t T = config.iterations > 0 ? config.iterations
                                          : static_cast<int64_t>(std::ceil(config.epochs * N / static_cast<double>(G)));
  uint64_t names_hash = Fnv("");
  for (size_t i = 0; i < train_pairs.size(); ++i) names_hash = Fnv(train_pairs.name(i) + "\n", names_hash);

  Module& module = model->module();
  AdamOptions adam_options;
  adam_options.lr = config.lr;
  adam_options.beta1 = config.beta1;
  adam_options.beta2 = config.beta2;
  adam_options.eps = config.eps;
  adam_options.weight_decay = config.weight_decay;
  Adam adam(model->ParamGroups(), adam_options);

  int64_t start = 0;
  if (!options.resume.empty()) {
    const Metadata meta = LoadCheckpoint(options.resume, &module, &adam);
    auto get = [&](const std::string& key) {
      auto it = meta.find(key);
      if (it == meta.end()) throw FormatError("'" + options.resume + "' is not a training checkpoint (no '" + key + "')");
      return it->second;
    };
    if (get("format") != kCheckpointFormat) throw FormatError("'" + options.resume + "': unknown checkpoint format '" + get("format") + "'");
    auto expect = [&](const std::string& key, const std::string& now, const std::string& what) {
      if (get(key) != now) {
        throw InvalidArgument("cannot resume from '" + options.resume + "': " + what + " was " + get(key) + ", now " + now);
      }
    };
    expect("model", model->spec(), "the model");
    expect("seed", std::to_string(config.seed), "the seed");
    expect("global_batch", std::to_string(G), "the global batch (batch_size x accumulation x processes)");
    expect("pairs_hash", Hex(names_hash), "the training set (pair names hash)");
    start = std::atoll(get("iteration").c_str());
    const int64_t epoch = start * G / N;
    std::string order;
    for (int64_t v : EpochOrder(config.seed, epoch, train_pairs.size())) order += std::to_string(v) + ",";
    expect("order_hash", Hex(Fnv(order)), "the data order of epoch " + std::to_string(epoch));
    if (start < 0 || start > T) throw InvalidArgument("checkpoint iteration " + std::to_string(start) + " is outside 0.." + std::to_string(T));
  }

  namespace fs = std::filesystem;
  const std::string csv_path = (fs::path(options.out_dir) / "log.csv").string();
  const std::string png_path = (fs::path(options.out_dir) / "curves.png").string();
  std::vector<std::string> rows;
  if (main) {
    std::error_code ec;
    fs::create_directories(options.out_dir, ec);
    if (ec || !fs::is_directory(options.out_dir)) throw IoError("cannot create output folder '" + options.out_dir + "': " + ec.message());
    if (start > 0) rows = KeptRows(csv_path, start);
  }
  auto write_log = [&] {
    std::string text = std::string(kCsvHeader) + "\n";
    for (const auto& r : rows) text += r + "\n";
    io::WriteFileAtomic(csv_path, text);
    WriteCurvesPng(csv_path, png_path);
  };
  auto checkpoint = [&](int64_t iteration, const std::string& name) {
    const std::string path = (fs::path(options.out_dir) / name).string();
    if (!main) return path;
    const int64_t epoch = iteration * G / N;
    std::string order;
    for (int64_t v : EpochOrder(config.seed, epoch, train_pairs.size())) order += std::to_string(v) + ",";
    Metadata meta{{"format", kCheckpointFormat},
                  {"iteration", std::to_string(iteration)},
                  {"seed", std::to_string(config.seed)},
                  {"model", model->spec()},
                  {"global_batch", std::to_string(G)},
                  {"pairs", std::to_string(N)},
                  {"pairs_hash", Hex(names_hash)},
                  {"epoch", std::to_string(epoch)},
                  {"order_hash", Hex(Fnv(order))},
                  {"rng", "counter-based: every draw is a function of (seed, sample); next sample " +
                              std::to_string(iteration * G)},
                  {"config", config.source}};
    SaveCheckpoint(path, module, adam, meta);
    return path;
  };

  std::vector<Tensor> params;
  for (const auto& g : adam.groups()) for (const auto& p : g.params) params.push_back(p);
  int64_t np = 0;
  for (const auto& p : params) np += p.numel();
  const NamedTensors buffers = module.NamedBuffers();
  std::vector<std::vector<char>> saved(buffers.size());

  SampleStream stream(&train_pairs, config.seed, config.crop_width, config.crop_height,
                      AugmentOptions{config.color_jitter, config.asymmetric_gain, config.vertical_flip});
  module.Train();
  TrainResult result;
  result.first_iteration = result.last_iteration = start;
  const auto t0 = std::chrono::steady_clock::now();
  const bool tty = isatty(2);
  const int64_t stop = options.stop_after > 0 ? std::min(options.stop_after, T) : T;
  std::vector<float> local, all;
  int64_t checkpointed = -1;
  std::vector<double> stats_local, stats_all;
  if (start == 0 && val_pairs && config.val_interval > 0 && main) {
    // The untrained model's figures, the baseline of the validation curve.
    ValidationMetrics vm = Validate(model.get(), val_pairs.get(), config.val_crop_width, config.val_crop_height);
    result.validations.push_back(vm);
    rows.push_back("0,0," + Num(LrAt(config, 0)) + ",,,,," + Num(vm.epe) + "," + Num(vm.bad1) + "," + Num(vm.bad3) + "," +
                   Num(vm.d1));
  }
  for (int64_t t = start; t < stop; ++t) {
    const int64_t epoch = t * G / N;
    adam.set_lr(LrAt(config, epoch));
    local.assign(static_cast<size_t>(A) * np + params.size(), 0.0f);
    stats_local.assign(static_cast<size_t>(A) * 4, 0.0);
    for (int a = 0; a < A; ++a) {
      const int m = rank * A + a;
      const Batch batch = stream.Make(t * G + static_cast<int64_t>(m) * B, B);
      module.ZeroGrad();
      MicroStats s;
      {
        const float* g = batch.gt.data<float>();
        for (int64_t i = 0; i < batch.gt.numel(); ++i) s.valid += g[i] > 0.0f && g[i] < model->max_disparity();
      }
      if (s.valid > 0) {
        LossTerms terms = model->Loss(batch);
        s.valid = 0;
        Accumulate(terms.disparity, batch.gt, model->max_disparity(), nullptr, &s);
        s.loss = terms.total.item();
        terms.total.Backward();
        float* out = local.data() + static_cast<size_t>(a) * np;
        for (size_t i = 0; i < params.size(); ++i) {
          const Tensor g = params[i].grad();
          if (g.defined()) {
            std::memcpy(out, g.data<float>(), sizeof(float) * static_cast<size_t>(g.numel()));
            local[static_cast<size_t>(A) * np + i] = 1.0f;
          }
          out += params[i].numel();
        }
      }
      // BN running statistics follow micro-batch 0 only.
      for (size_t b = 0; b < buffers.size(); ++b) {
        Tensor buf = buffers[b].second;
        char* raw = static_cast<char*>(buf.raw());
        if (a == 0) saved[b].assign(raw, raw + buf.nbytes());
        else std::memcpy(raw, saved[b].data(), buf.nbytes());
      }
      double* st = stats_local.data() + static_cast<size_t>(a) * 4;
      st[0] = s.loss, st[1] = s.abs_sum, st[2] = s.d1, st[3] = s.valid;
    }
    module.ZeroGrad();
    comm->AllGather(local, &all);
    comm->AllGather(stats_local, &stats_all);
    // Sum micro-batch gradients in global order m = 0..M-1.
    const size_t block = static_cast<size_t>(A) * np + params.size();
    std::vector<float> sum(static_cast<size_t>(np), 0.0f);
    for (int m = 0; m < M; ++m) {
      const float* g = all.data() + static_cast<size_t>(m / A) * block + static_cast<size_t>(m % A) * np;
      for (int64_t i = 0; i < np; ++i) sum[i] += g[i];
    }
    const float inv = 1.0f / static_cast<float>(M);
    int64_t offset = 0;
    for (size_t i = 0; i < params.size(); ++i) {
      bool any = false;
      for (int r = 0; r < P; ++r) any = any || all[static_cast<size_t>(r) * block + static_cast<size_t>(A) * np + i] != 0.0f;
      const int64_t n = params[i].numel();
      if (any) {
        Tensor g = Tensor::Empty(params[i].shape());
        float* d = g.data<float>();
        for (int64_t j = 0; j < n; ++j) d[j] = sum[offset + j] * inv;
        params[i].set_grad(g);
      }
      offset += n;
    }
    adam.Step();
    module.ZeroGrad();
    if (P > 1) {
      for (const auto& named : buffers) {
        Tensor buf = named.second;
        comm->Broadcast(buf.raw(), buf.nbytes());
      }
    }
    double loss = 0, abs_sum = 0, d1 = 0, valid = 0, counted = 0;
    for (int m = 0; m < M; ++m) {
      const double* st = stats_all.data() + static_cast<size_t>(m) * 4;
      if (st[3] > 0) { loss += st[0]; counted += 1; }
      abs_sum += st[1], d1 += st[2], valid += st[3];
    }
    loss = counted > 0 ? loss / counted : 0.0;
    const double epe = valid > 0 ? abs_sum / valid : 0.0, d1_pct = valid > 0 ? 100.0 * d1 / valid : 0.0;
    result.losses.push_back(loss);
    result.epes.push_back(epe);
    result.last_iteration = t + 1;
    const int64_t it = t + 1;
    const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    const double speed = (it - start) / std::max(elapsed, 1e-9);
    const bool last = it == stop;
    const bool validate = val_pairs && ((config.val_interval > 0 && it % config.val_interval == 0) || (last && it == T));
    ValidationMetrics vm;
    if (validate && main) {
      vm = Validate(model.get(), val_pairs.get(), config.val_crop_width, config.val_crop_height);
      vm.iteration = it;
      result.validations.push_back(vm);
    }
    if (main) {
      if (it % config.log_interval == 0 || last || validate) {
        std::string row = std::to_string(it) + "," + Num(static_cast<double>(t * G) / N) + "," + Num(adam.lr()) + "," +
                          Num(loss) + "," + Num(epe) + "," + Num(d1_pct) + "," + Num(speed);
        row += validate ? "," + Num(vm.epe) + "," + Num(vm.bad1) + "," + Num(vm.bad3) + "," + Num(vm.d1) : ",,,,";
        rows.push_back(row);
        write_log();
      }
      if (options.progress && (tty || it % std::max<int64_t>(1, T / 20) == 0 || last)) {
        const int width = 24;
        const int filled = static_cast<int>(width * it / T);
        std::fprintf(stderr, "%s[%s%s] %lld/%lld loss %.4g epe %.3g d1 %.1f%% %.2f it/s ETA %s", tty ? "\r" : "",
                     std::string(filled, '#').c_str(), std::string(width - filled, ' ').c_str(),
                     static_cast<long long>(it), static_cast<long long>(T), loss, epe, d1_pct, speed,
                     Duration((T - it) / std::max(speed, 1e-9)).c_str());
        if (validate) std::fprintf(stderr, " | val epe %.3g bad3 %.1f%%", vm.epe, vm.bad3);
        std::fprintf(stderr, "%s", tty && !last ? "" : "\n");
      }
    }
    if (config.checkpoint_interval > 0 && it % config.checkpoint_interval == 0) {
      result.last_checkpoint = checkpoint(it, "checkpoint_" + std::to_string(it) + ".safetensors");
      checkpointed = it;
    }
    if (options.interrupt != nullptr && !last && AnyRankInterrupted(*options.interrupt, comm)) {
      result.interrupted = true;
      break;
    }
  }
  if (result.last_iteration == T) {
    result.last_checkpoint = checkpoint(T, "checkpoint_final.safetensors");
  } else if (checkpointed != result.last_iteration) {
    result.last_checkpoint = checkpoint(result.last_iteration, "checkpoint_" + std::to_string(result.last_iteration) + ".safetensors");
  }
  if (main && rows.empty()) write_log();
  comm->Barrier();
  result.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return result;
}

size_t ExportCheckpointWeights(const std::string& checkpoint, const std::string& output) {
  SafetensorsContent content = ReadSafetensors(checkpoint);
  TensorMap weights;
  for (const auto& [k, t] : content.tensors) {
    if (k.rfind("model.", 0) == 0) weights[k.substr(6)] = t;
  }
  if (weights.empty()) throw FormatError("'" + checkpoint + "' holds no model.* tensors: not a training checkpoint");
  Metadata meta;
  for (const char* key : {"model", "iteration", "seed"}) {
    auto it = content.metadata.find(key);
    if (it != content.metadata.end()) meta[key] = it->second;
  }
  WriteSafetensors(output, weights, meta);
  return weights.size();
}

}  // namespace stereo::nn::train
