// bench-nn: forward/backward timings of the kernels on LaC-GwcNet's layer shapes (256x512 input:
// 3-D cost-volume layers at 48 disparities x 64 x 128, the 2-D feature layer at 128 x 256).
#include "stereo/nn/bench.h"

#include <algorithm>
#include <chrono>
#include <ctime>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <functional>
#include <new>
#include <random>
#include <string>
#include <utility>
#include <vector>

#include "bench_internal.h"
#include "fma_peak.h"
#include "stereo/base/error.h"
#include "stereo/base/parallel.h"
#include "stereo/nn/kernels.h"

namespace stereo::nn::kernels {
namespace internal {

double ProcessCpuMs() {
  timespec t;
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
  return t.tv_sec * 1e3 + t.tv_nsec * 1e-6;
}

double MedianMs(int runs, const std::function<void()>& fn, double* cpu_ms) {
  fn();  // warm-up: page faults, scratch growth
  std::vector<double> ms, cpu;
  for (int i = 0; i < runs; ++i) {
    const double cpu_start = ProcessCpuMs();
    const auto start = std::chrono::steady_clock::now();
    fn();
    ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count());
    cpu.push_back(ProcessCpuMs() - cpu_start);
  }
  std::sort(ms.begin(), ms.end());
  std::sort(cpu.begin(), cpu.end());
  *cpu_ms = cpu[cpu.size() / 2];
  return ms[ms.size() / 2];
}

std::string Dims(const std::vector<long>& dims) {
  std::string s;
  for (long d : dims) s += (s.empty() ? "" : "x") + std::to_string(d);
  return s;
}

}  // namespace internal
namespace {
using internal::BenchOptions;
using internal::MedianMs;
using internal::OpResult;

// Cache-line (64-byte) aligned, as the engine's tensor storage is (stereo/base/buffer_allocator.h).
// malloc gives large vectors 16-byte alignment, so every vector store of a kernel would split a
// cache line, a cost (~2-3 % of the first conv's forward) the networks never pay.
template <typename T>
struct CacheLineAllocator {
  using value_type = T;
  CacheLineAllocator() = default;
  template <typename U>
  CacheLineAllocator(const CacheLineAllocator<U>&) {}
  T* allocate(size_t n) {
    void* p = std::aligned_alloc(64, (n * sizeof(T) + 63) / 64 * 64);
    if (p == nullptr) throw std::bad_alloc();
    return static_cast<T*>(p);
  }
  void deallocate(T* p, size_t) { std::free(p); }
  template <typename U>
  bool operator==(const CacheLineAllocator<U>&) const { return true; }
  template <typename U>
  bool operator!=(const CacheLineAllocator<U>&) const { return false; }
};
using Floats = std::vector<float, CacheLineAllocator<float>>;

Floats Random(size_t size, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> uniform(-1.0f, 1.0f);
  Floats v(size);
  for (float& e : v) e = uniform(rng);
  return v;
}

std::string Dims(std::initializer_list<int> dims) {
  return internal::Dims(std::vector<long>(dims.begin(), dims.end()));
}

// One convolution-like op: forward = fwd(x, w, b, y); backward = data then weight gradients.
// `flops` counts the forward multiply-adds x2; the backward does twice the forward's work.
template <typename Shape, typename Fwd, typename BwdData, typename BwdWeight>
OpResult BenchConvLike(const std::string& name, const std::string& shape_text, const Shape& s,
                       double flops, int runs, Fwd fwd, BwdData bwd_data, BwdWeight bwd_weight) {
  const auto x = Random(s.InputSize(), 1), w = Random(s.WeightSize(), 2), b = Random(size_t(s.k), 3);
  const auto dy = Random(s.OutputSize(), 4);
  Floats y(s.OutputSize()), dx(s.InputSize()), dw(s.WeightSize()), db(size_t(s.k));
  OpResult r;
  r.name = name;
  r.shape = shape_text;
  r.fwd_ms = MedianMs(runs, [&] { fwd(s, x.data(), w.data(), b.data(), y.data()); }, &r.fwd_cpu_ms);
  r.bwd_ms = MedianMs(runs, [&] {
    bwd_data(s, dy.data(), w.data(), dx.data());
    bwd_weight(s, dy.data(), x.data(), dw.data(), db.data());
  }, &r.bwd_cpu_ms);
  r.dx_ms = MedianMs(runs, [&] { bwd_data(s, dy.data(), w.data(), dx.data()); }, &r.dx_cpu_ms);
  r.dw_ms = MedianMs(runs, [&] { bwd_weight(s, dy.data(), x.data(), dw.data(), db.data()); }, &r.dw_cpu_ms);
  r.gflops = flops / (r.fwd_ms * 1e6);
  r.bwd_gflops = 2 * flops / (r.bwd_ms * 1e6);
  return r;
}

OpResult BenchConv3d(const std::string& name, const Conv3dShape& s, int runs) {
  const std::string shape = Dims({s.n, s.c, s.d, s.h, s.w}) + " -> " +
                            Dims({s.n, s.k, s.out_d(), s.out_h(), s.out_w()}) + " k" + Dims({s.t, s.r, s.s}) +
                            " s" + std::to_string(s.stride_d) + " p" + std::to_string(s.pad_d);
  return BenchConvLike(name, shape, s, Conv3dFlops(s), runs, Conv3dForward<float>,
                       Conv3dBackwardData<float>, Conv3dBackwardWeight<float>);
}

OpResult BenchTransposed(const std::string& name, const ConvTranspose3dShape& s, int runs) {
  const std::string shape = Dims({s.n, s.c, s.d, s.h, s.w}) + " -> " +
                            Dims({s.n, s.k, s.out_d(), s.out_h(), s.out_w()}) + " k" + Dims({s.t, s.r, s.s}) +
                            " s" + std::to_string(s.stride_d) + " p" + std::to_string(s.pad_d) + " op" +
                            std::to_string(s.output_padding_d);
  return BenchConvLike(name, shape, s, ConvTranspose3dFlops(s), runs, ConvTranspose3dForward<float>,
                       ConvTranspose3dBackwardData<float>, ConvTranspose3dBackwardWeight<float>);
}

OpResult BenchConv2d(const std::string& name, const Conv2dShape& s, int runs) {
  const std::string shape = Dims({s.n, s.c, s.h, s.w}) + " -> " + Dims({s.n, s.k, s.out_h(), s.out_w()}) +
                            " k" + Dims({s.r, s.s}) + " s" + std::to_string(s.stride_h) + " p" +
                            std::to_string(s.pad_h);
  return BenchConvLike(name, shape, s, Conv2dFlops(s), runs, Conv2dForward<float>, Conv2dBackwardData<float>,
                       Conv2dBackwardWeight<float>);
}

Conv3dShape Conv3x3x3(int c, int d, int h, int w, int k, int stride) {
  Conv3dShape s;
  s.n = 1, s.c = c, s.d = d, s.h = h, s.w = w, s.k = k;
  s.t = s.r = s.s = 3;
  s.stride_d = s.stride_h = s.stride_w = stride;
  s.pad_d = s.pad_h = s.pad_w = 1;
  return s;
}

std::vector<OpResult> RunAll(const BenchOptions& options) {
  const int scale = options.quick ? 4 : 1;
  const int d = 48 / scale, h = 64 / scale, w = 128 / scale;
  const auto wanted = [&](const char* name) { return options.only.empty() || options.only == name; };
  std::vector<OpResult> results;
  if (wanted("conv3d_3x3x3_64to32")) {
    results.push_back(BenchConv3d("conv3d_3x3x3_64to32", Conv3x3x3(64, d, h, w, 32, 1), options.runs));
  }
  if (wanted("conv3d_3x3x3_32to32")) {
    results.push_back(BenchConv3d("conv3d_3x3x3_32to32", Conv3x3x3(32, d, h, w, 32, 1), options.runs));
  }
  if (wanted("conv3d_3x3x3_32to64_s2")) {
    results.push_back(BenchConv3d("conv3d_3x3x3_32to64_s2", Conv3x3x3(32, d, h, w, 64, 2), options.runs));
  }
  if (wanted("convtranspose3d_3x3x3_64to32_s2")) {
    ConvTranspose3dShape t;
    t.n = 1, t.c = 64, t.d = d / 2, t.h = h / 2, t.w = w / 2, t.k = 32;
    t.t = t.r = t.s = 3;
    t.stride_d = t.stride_h = t.stride_w = 2;
    t.pad_d = t.pad_h = t.pad_w = 1;
    t.output_padding_d = t.output_padding_h = t.output_padding_w = 1;
    results.push_back(BenchTransposed("convtranspose3d_3x3x3_64to32_s2", t, options.runs));
  }
  if (wanted("conv2d_3x3_32to32")) {
    Conv2dShape s2;
    s2.n = 1, s2.c = 32, s2.h = 128 / scale, s2.w = 256 / scale, s2.k = 32;
    s2.r = s2.s = 3;
    s2.pad_h = s2.pad_w = 1;
    results.push_back(BenchConv2d("conv2d_3x3_32to32", s2, options.runs));
  }
  // The 2-D backbone of LaC-GwcNet at a 256x512 input: firstconv (stride 2, 1/2), and the 3x3
  // convolutions of layer2 / layer3 / layer4 (dilation 2) and lastconv (368 channels) at 1/4.
  struct Backbone {
    const char* name;
    int c, h, w, k, stride, dilation;
  };
  for (const Backbone& b : {Backbone{"conv2d_3x3_3to32_s2", 3, 256, 512, 32, 2, 1},
                            Backbone{"conv2d_3x3_64to64_q", 64, 64, 128, 64, 1, 1},
                            Backbone{"conv2d_3x3_128to128_d2_q", 128, 64, 128, 128, 1, 2},
                            Backbone{"conv2d_3x3_368to128_q", 368, 64, 128, 128, 1, 1}}) {
    if (!wanted(b.name)) continue;
    Conv2dShape s2;
    s2.n = 1, s2.c = b.c, s2.h = b.h / scale, s2.w = b.w / scale, s2.k = b.k;
    s2.r = s2.s = 3;
    s2.stride_h = s2.stride_w = b.stride;
    s2.pad_h = s2.pad_w = b.dilation;
    s2.dilation_h = s2.dilation_w = b.dilation;
    results.push_back(BenchConv2d(b.name, s2, options.runs));
  }
  internal::RunOpBenches(options, &results);
  return results;
}

}  // namespace

bool BenchNnOptions::IsValid(std::string* error) const {
  for (const auto& [name, value] : {std::pair<const char*, int>{"runs", runs}, {"threads", threads}}) {
    if (value < 1 || value > 1000) {
      *error = std::string(name) + " must be in 1..1000, got " + std::to_string(value);
      return false;
    }
  }
  return true;
}

const char* BenchNnDescription() {
  return "Times forward and backward of every op on LaC-GwcNet's shapes at 256x512 input.\n"
         "  convolutions: gflops / peak_fraction of the forward pass against an FMA loop measured in the\n"
         "    same run; bwd_ms = backward-data + backward-weight; dx_ms / dw_ms time each alone (dw with the\n"
         "    bias gradient), dx / dw peak = its flops (those of the forward) per second over the peak.\n"
         "  other ops (lsp_*, *_volume, trilinear_*, softmax_*, log_softmax_*, sum_*, grid_sample_*,\n"
         "    add/mul/relu on a 3-D activation): gflops = peak_fraction = 0; fwd_gbps / bwd_gbps = the minimal bytes the\n"
         "    pass must move (inputs read once + outputs written once) per second. bwd_ms times the op's\n"
         "    backward rule alone (output gradient -> input gradients).\n"
         "  --memory  also run a NoGrad LaC-sized inference chain and report the buffer pool's peak\n"
         "    (live + cached) and the process's peak-RSS growth next to the largest live activations\n"
         "    + the scratch the kernels allocate for the chain's largest conv (Conv3dWorkspaceBytes).\n"
         "  --only OP runs one op (or 'memory' for the probe alone); --quick uses shapes / 4 per dim.\n"
         "  --model SPEC times a whole network instead (see `stereo bench-nn --model --help`).";
}

void RunBenchNn(const BenchNnOptions& options) {
  std::string error;
  if (!options.IsValid(&error)) throw InvalidArgument("bench-nn: " + error);
  const int previous_threads = NumThreads();
  SetNumThreads(options.threads);
  double peak_per_cpu_second = 0.0;
  const double peak =
      internal::MeasureFmaPeakGflops(options.threads, options.quick ? 0.1 : 0.5, &peak_per_cpu_second);
  std::vector<OpResult> results;
  internal::MemoryReport memory;
  const bool memory_only = options.only == "memory";
  if (!memory_only) results = RunAll(options);
  if (options.memory || memory_only) memory = internal::RunMemoryProbe(options);
  SetNumThreads(previous_threads);
  if (results.empty() && !memory_only) throw InvalidArgument("bench-nn: --only '" + options.only + "' names no op");
  for (OpResult& r : results) {
    r.peak_fraction = peak > 0 ? r.gflops / peak : 0.0;
    // Same ratio in CPU-time terms: flops per CPU-second of the op over those of the FMA loop.
    r.cpu_peak_fraction = peak_per_cpu_second > 0 && r.fwd_cpu_ms > 0
                              ? (r.gflops * r.fwd_ms / r.fwd_cpu_ms) / peak_per_cpu_second
                              : 0.0;
  }

  if (options.json) {
    std::printf("{\"peak_gflops\": %.2f, \"peak_gflops_per_cpu_second\": %.2f, \"threads\": %d, \"ops\": [", peak,
                peak_per_cpu_second, options.threads);
    for (size_t i = 0; i < results.size(); ++i) {
      const OpResult& r = results[i];
      std::printf("%s\n  {\"name\": \"%s\", \"shape\": \"%s\", \"fwd_ms\": %.3f, \"bwd_ms\": %.3f, "
                  "\"gflops\": %.2f, \"bwd_gflops\": %.2f, \"peak_fraction\": %.4f, \"fwd_cpu_ms\": %.3f, "
                  "\"bwd_cpu_ms\": %.3f, \"cpu_peak_fraction\": %.4f, \"fwd_gbps\": %.2f, \"bwd_gbps\": %.2f, "
                  "\"dx_ms\": %.3f, \"dw_ms\": %.3f, \"dx_cpu_ms\": %.3f, \"dw_cpu_ms\": %.3f}",
                  i ? "," : "", r.name.c_str(), r.shape.c_str(), r.fwd_ms, r.bwd_ms, r.gflops, r.bwd_gflops,
                  r.peak_fraction, r.fwd_cpu_ms, r.bwd_cpu_ms, r.cpu_peak_fraction, r.fwd_gbps, r.bwd_gbps,
                  r.dx_ms, r.dw_ms, r.dx_cpu_ms, r.dw_cpu_ms);
    }
    std::printf("\n]");
    if (options.memory || memory_only) {
      std::printf(",\n\"memory\": {\"chain\": \"%s\", \"largest_live_mib\": %.1f, \"workspace_mib\": %.1f, "
                  "\"pool_peak_mib\": %.1f, \"pool_peak_live_mib\": %.1f, \"vm_hwm_delta_mib\": %.1f, \"ms\": %.1f, "
                  "\"unbounded_pool_peak_mib\": %.1f, \"unbounded_vm_hwm_delta_mib\": %.1f}",
                  memory.chain.c_str(), memory.largest_live_mib, memory.workspace_mib, memory.pool_peak_mib,
                  memory.pool_peak_live_mib, memory.vm_hwm_delta_mib, memory.ms, memory.unbounded_pool_peak_mib,
                  memory.unbounded_vm_hwm_delta_mib);
    }
    std::printf("}\n");
  } else {
    std::printf("measured fp32 FMA peak: %.1f GFLOP/s on %d threads (%.1f per CPU-second)\n", peak,
                options.threads, peak_per_cpu_second);
    std::printf("%-34s %-52s %10s %10s %8s %8s %6s %6s %8s %8s\n", "op", "shape", "fwd ms", "bwd ms", "fwd GF/s",
                "bwd GF/s", "peak", "cpu", "fwd GB/s", "bwd GB/s");
    for (const OpResult& r : results) {
      std::printf("%-34s %-52s %10.2f %10.2f %8.1f %8.1f %5.1f%% %5.1f%% %8.1f %8.1f\n", r.name.c_str(),
                  r.shape.c_str(), r.fwd_ms, r.bwd_ms, r.gflops, r.bwd_gflops, 100 * r.peak_fraction,
                  100 * r.cpu_peak_fraction, r.fwd_gbps, r.bwd_gbps);
    }
    bool any_split = false;
    for (const OpResult& r : results) any_split = any_split || r.dx_ms > 0;
    if (any_split) {
      std::printf("backward split (each half timed alone; dw includes the bias gradient):\n");
      std::printf("%-34s %10s %10s %10s %10s %8s %8s\n", "op", "dx ms", "dx cpu", "dw ms", "dw cpu", "dx peak",
                  "dw peak");
      for (const OpResult& r : results) {
        if (r.dx_ms <= 0) continue;
        // Each half does the forward's multiply-adds: gflops * fwd_ms = its MFLOP, / ms = GFLOP/s.
        const double mflop = r.gflops * r.fwd_ms;
        std::printf("%-34s %10.2f %10.2f %10.2f %10.2f %7.1f%% %7.1f%%\n", r.name.c_str(), r.dx_ms, r.dx_cpu_ms,
                    r.dw_ms, r.dw_cpu_ms, peak > 0 ? 100 * mflop / r.dx_ms / peak : 0.0,
                    peak > 0 ? 100 * mflop / r.dw_ms / peak : 0.0);
      }
    }
    if (options.memory || memory_only) {
      std::printf("NoGrad memory probe: %s\n  largest live activations %.1f MiB + largest conv's kernel workspace"
                  " (Conv3dWorkspaceBytes, %d threads) %.1f MiB = %.1f MiB;"
                  " buffer pool peak %.1f MiB (live %.1f MiB); process peak RSS growth %.1f MiB; %.1f ms\n"
                  "  without the pool's footprint bound (every dead buffer cached): pool peak %.1f MiB,"
                  " peak RSS growth %.1f MiB\n",
                  memory.chain.c_str(), memory.largest_live_mib, options.threads, memory.workspace_mib,
                  memory.largest_live_mib + memory.workspace_mib, memory.pool_peak_mib, memory.pool_peak_live_mib,
                  memory.vm_hwm_delta_mib, memory.ms, memory.unbounded_pool_peak_mib,
                  memory.unbounded_vm_hwm_delta_mib);
    }
  }
  std::fflush(stdout);
}

}  // namespace stereo::nn::kernels
