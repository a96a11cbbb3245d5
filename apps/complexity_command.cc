// `stereo complexity -p SPEC --size WxH`: parameters and convolution MACs per part of a network
// and the measured peak memory of one inference, laid out as the complexity table of the LaC
// paper (parameters in M, MACs in G, memory in GB).
#include <chrono>
#include <cstdio>
#include <map>
#include <string>
#include <vector>

#include "cli_util.h"
#include "commands.h"
#include "flags.h"
#include "network_flags.h"
#include "stereo/base/error.h"
#include "stereo/base/parallel.h"
#include "stereo/core/pipeline.h"
#include "stereo/core/registry.h"
#include "stereo/core/spec.h"
#include "stereo/nn/autograd.h"
#include "stereo/nn/stages/lac_gwcnet_stage.h"
#include "stereo/stages/builtin.h"

namespace stereo::cli {
namespace {

// What the table prints for one network.
struct Complexity {
  std::vector<std::pair<std::string, int64_t>> parameters;  // groups, in the network's order
  int64_t total_parameters = 0;
  std::vector<std::pair<std::string, int64_t>> macs;        // convolution MACs per part
  int64_t input_width = 0, input_height = 0;                // the padded network input
  double seconds = 0.0;                                     // the one inference, wall clock
};

// Sums the parameters of `net` into groups; group_of(key) returns the group's index.
template <typename GroupOf>
std::vector<std::pair<std::string, int64_t>> GroupParameters(const nn::Module& net, std::vector<std::string> names,
                                                             GroupOf group_of) {
  std::vector<std::pair<std::string, int64_t>> groups;
  for (auto& n : names) groups.emplace_back(std::move(n), 0);
  for (const auto& [key, t] : net.NamedParameters()) groups[group_of(key)].second += t.numel();
  return groups;
}

bool StartsWith(const std::string& s, const char* prefix) { return s.rfind(prefix, 0) == 0; }

// One eval-mode inference of `net` (anything with Run(left, right).macs) on random images of
// the network input size: its MACs and wall time.
template <typename Net>
Complexity TimeOneInference(Net* net, int64_t width, int64_t height, nn::Rng* rng) {
  Complexity c;
  c.input_width = width;
  c.input_height = height;
  const auto start = std::chrono::steady_clock::now();
  {
    nn::NoGradGuard no_grad;
    const nn::Tensor left = nn::Tensor::Randn({1, 3, height, width}, rng);
    const nn::Tensor right = nn::Tensor::Randn({1, 3, height, width}, rng);
    c.macs = net->Run(left, right).macs;
  }
  c.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return c;
}

Complexity MeasureLacGwcNet(const nn::LacGwcNetStageOptions& options, int width, int height, nn::Rng* rng) {
  nn::models::LacGwcNet net(options.ToModelOptions(), rng);
  net.Eval();
  net.set_keep_volumes(false);
  Complexity c = TimeOneInference(&net, (width + 15) / 16 * 16, (height + 15) / 16 * 16, rng);
  c.parameters = GroupParameters(
      net, {"feature extraction (CF)", "LSP branch", "dres0 + dres1", "hourglasses (3)", "classifiers (3)", "refinement"},
      [](const std::string& key) -> size_t {
        if (StartsWith(key, "feature_extraction.")) {
          return key.find(".embedding") != std::string::npos || key.find(".to_sf") != std::string::npos ? 1 : 0;
        }
        if (StartsWith(key, "dres0.") || StartsWith(key, "dres1.")) return 2;
        if (StartsWith(key, "dres")) return 3;
        if (StartsWith(key, "classif")) return 4;
        return 5;
      });
  c.total_parameters = net.NumParameters();
  return c;
}

Complexity MeasureGanet(const nn::GanetStageOptions& options, int width, int height, nn::Rng* rng) {
  nn::models::LacGanet net(options.ToModelOptions());
  net.Eval();
  Complexity c = TimeOneInference(&net, (width + 47) / 48 * 48, (height + 47) / 48 * 48, rng);
  c.parameters = GroupParameters(
      net, {"feature net (shared)", "conv_x + conv_y", "guidance (+ conv_start, conv_refine)", "LSP branch",
            "cost aggregation (3-D, SGA, heads)", "refinement (CSR)"},
      [](const std::string& key) -> size_t {
        if (StartsWith(key, "feature.")) return 0;
        if (StartsWith(key, "conv_x.") || StartsWith(key, "conv_y.")) return 1;
        if (StartsWith(key, "embedding_l") || StartsWith(key, "to_sf_l") || StartsWith(key, "lsp_fuse.")) return 3;
        if (StartsWith(key, "cost_agg.")) return 4;
        if (StartsWith(key, "refine_module.")) return 5;
        return 2;
      });
  c.total_parameters = net.NumParameters();
  return c;
}

}  // namespace

int RunComplexity(int argc, char** argv) {
  std::string spec_text = "lac_gwcnet", size = "960x540";
  int threads = 2;
  bool json = false;
  FlagParser flags("complexity", "stereo complexity [-p SPEC] [--size WxH] [--threads N] [--json]",
                   "Parameters and convolution multiply-accumulates per part of a network, and the time and\n"
                   "peak resident memory of one inference (eval mode, no autograd, random weights and inputs)\n"
                   "at the given size, as in the LaC paper's complexity table.");
  flags.String("-p", "--pipeline", &spec_text, "SPEC",
               "a network stage: lac_gwcnet, ganet_deep, lac_ganet or a spec such as 'lac_gwcnet(refine=dsr)' "
               "(default lac_gwcnet)");
  flags.String("", "--size", &size, "WxH", "input width x height (default 960x540)");
  flags.Int("", "--threads", &threads, "worker threads, -1 = all cores (default 2)");
  flags.Bool("--json", &json, "print one JSON object");
  if (!flags.Parse(argc, argv)) return 0;
  if (threads == 0 || threads < -1) throw UsageError("--threads: expected -1 or a positive count");
  int width = 0, height = 0;
  ParseSizeFlag(size, "--size", &width, &height);
  const NetworkSpec network = ParseNetworkSpec(spec_text, "-p");
  SetNumThreads(threads);
  nn::Rng rng(1);
  const Complexity c = network.is_ganet() ? MeasureGanet(network.GanetOptions(), width, height, &rng)
                                          : MeasureLacGwcNet(network.LacGwcNetOptions(), width, height, &rng);
  const double peak_gb = static_cast<double>(PeakRssBytes()) / (1024.0 * 1024.0 * 1024.0);
  int64_t total_macs = 0;
  for (const auto& [name, m] : c.macs) total_macs += m;
  if (json) {
    std::printf("{\"model\": \"%s\", \"width\": %d, \"height\": %d, \"parameters\": %lld, \"macs\": %lld, "
                "\"seconds\": %.2f, \"peak_rss_gb\": %.3f, \"parameter_groups\": {",
                spec_text.c_str(), width, height, static_cast<long long>(c.total_parameters),
                static_cast<long long>(total_macs), c.seconds, peak_gb);
    for (size_t i = 0; i < c.parameters.size(); ++i) {
      std::printf("%s\"%s\": %lld", i ? ", " : "", c.parameters[i].first.c_str(),
                  static_cast<long long>(c.parameters[i].second));
    }
    std::printf("}, \"mac_groups\": {");
    for (size_t i = 0; i < c.macs.size(); ++i) {
      std::printf("%s\"%s\": %lld", i ? ", " : "", c.macs[i].first.c_str(), static_cast<long long>(c.macs[i].second));
    }
    std::printf("}}\n");
    return 0;
  }
  std::printf("model   %s at %dx%d (network input %lldx%lld), %d thread(s)\n", spec_text.c_str(), width, height,
              static_cast<long long>(c.input_width), static_cast<long long>(c.input_height), NumThreads());
  std::printf("\n%-46s %10s\n", "parameters", "M");
  for (const auto& [name, n] : c.parameters) {
    if (n > 0) std::printf("  %-44s %10.3f\n", name.c_str(), static_cast<double>(n) / 1e6);
  }
  std::printf("  %-44s %10.3f  (%lld)\n", "total", static_cast<double>(c.total_parameters) / 1e6,
              static_cast<long long>(c.total_parameters));
  std::printf("\n%-46s %10s\n", "convolution MACs (inference)", "G");
  for (const auto& [name, m] : c.macs) std::printf("  %-44s %10.2f\n", name.c_str(), static_cast<double>(m) / 1e9);
  std::printf("  %-44s %10.2f\n", "total", static_cast<double>(total_macs) / 1e9);
  std::printf("\n%-46s %10.2f s\n", "inference time (one run)", c.seconds);
  std::printf("%-46s %10.2f GB\n", "peak memory (process peak RSS)", peak_gb);
  return 0;
}

}  // namespace stereo::cli
