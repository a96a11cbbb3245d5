// `stereo complexity -p SPEC --size WxH`: parameters and convolution MACs per part of a network
// and the measured peak memory of one inference, laid out as the complexity table of the LaC
// paper (parameters in M, MACs in G, memory in GB).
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

// Parameter groups by key prefix, in the network's order.
std::vector<std::pair<std::string, int64_t>> ParameterGroups(const nn::Module& net) {
  std::vector<std::pair<std::string, int64_t>> groups = {
      {"feature extraction (CF)", 0}, {"LSP branch", 0}, {"dres0 + dres1", 0}, {"hourglasses (3)", 0},
      {"classifiers (3)", 0},         {"refinement", 0}};
  for (const auto& [key, t] : net.NamedParameters()) {
    size_t g = 5;
    if (key.rfind("feature_extraction.", 0) == 0) {
      const bool lsp = key.find(".embedding") != std::string::npos || key.find(".to_sf") != std::string::npos;
      g = lsp ? 1 : 0;
    } else if (key.rfind("dres0.", 0) == 0 || key.rfind("dres1.", 0) == 0) {
      g = 2;
    } else if (key.rfind("dres", 0) == 0) {
      g = 3;
    } else if (key.rfind("classif", 0) == 0) {
      g = 4;
    }
    groups[g].second += t.numel();
  }
  return groups;
}

}  // namespace

int RunComplexity(int argc, char** argv) {
  std::string spec_text = "lac_gwcnet", size = "960x540";
  int threads = 2;
  bool json = false;
  FlagParser flags("complexity", "stereo complexity [-p SPEC] [--size WxH] [--threads N] [--json]",
                   "Parameters and convolution multiply-accumulates per part of a network, and the peak\n"
                   "resident memory of one inference (eval mode, no autograd, random weights and inputs)\n"
                   "at the given size, as in the LaC paper's complexity table.");
  flags.String("-p", "--pipeline", &spec_text, "SPEC", "a network stage, e.g. 'lac_gwcnet(refine=dsr)' (default lac_gwcnet)");
  flags.String("", "--size", &size, "WxH", "input width x height (default 960x540)");
  flags.Int("", "--threads", &threads, "worker threads, -1 = all cores (default 2)");
  flags.Bool("--json", &json, "print one JSON object");
  if (!flags.Parse(argc, argv)) return 0;
  if (threads == 0 || threads < -1) throw UsageError("--threads: expected -1 or a positive count");
  int width = 0, height = 0;
  ParseSizeFlag(size, "--size", &width, &height);
  const auto options = NetworkStageOptions(spec_text, "-p");
  SetNumThreads(threads);
  nn::Rng rng(1);
  nn::models::LacGwcNet net(options.ToModelOptions(), &rng);
  net.Eval();
  net.set_keep_volumes(false);
  const int64_t h = (height + 15) / 16 * 16, w = (width + 15) / 16 * 16;
  nn::models::LacGwcNetOutput out;
  {
    nn::NoGradGuard no_grad;
    const nn::Tensor left = nn::Tensor::Randn({1, 3, h, w}, &rng), right = nn::Tensor::Randn({1, 3, h, w}, &rng);
    out = net.Run(left, right);
  }
  const double peak_gb = static_cast<double>(PeakRssBytes()) / (1024.0 * 1024.0 * 1024.0);
  const auto params = ParameterGroups(net);
  int64_t total_macs = 0;
  for (const auto& [name, m] : out.macs) total_macs += m;
  if (json) {
    std::printf("{\"model\": \"%s\", \"width\": %d, \"height\": %d, \"parameters\": %lld, \"macs\": %lld, "
                "\"peak_rss_gb\": %.3f, \"parameter_groups\": {",
                spec_text.c_str(), width, height, static_cast<long long>(net.NumParameters()),
                static_cast<long long>(total_macs), peak_gb);
    for (size_t i = 0; i < params.size(); ++i) {
      std::printf("%s\"%s\": %lld", i ? ", " : "", params[i].first.c_str(), static_cast<long long>(params[i].second));
    }
    std::printf("}, \"mac_groups\": {");
    for (size_t i = 0; i < out.macs.size(); ++i) {
      std::printf("%s\"%s\": %lld", i ? ", " : "", out.macs[i].first.c_str(), static_cast<long long>(out.macs[i].second));
    }
    std::printf("}}\n");
    return 0;
  }
  std::printf("model   %s at %dx%d (network input %lldx%lld), %d thread(s)\n", spec_text.c_str(), width, height,
              static_cast<long long>(w), static_cast<long long>(h), NumThreads());
  std::printf("\n%-34s %12s\n", "parameters", "M");
  for (const auto& [name, n] : params) {
    if (n > 0) std::printf("  %-32s %12.3f\n", name.c_str(), static_cast<double>(n) / 1e6);
  }
  std::printf("  %-32s %12.3f  (%lld)\n", "total", static_cast<double>(net.NumParameters()) / 1e6,
              static_cast<long long>(net.NumParameters()));
  std::printf("\n%-34s %12s\n", "convolution MACs (inference)", "G");
  for (const auto& [name, m] : out.macs) std::printf("  %-32s %12.2f\n", name.c_str(), static_cast<double>(m) / 1e9);
  std::printf("  %-32s %12.2f\n", "total", static_cast<double>(total_macs) / 1e9);
  std::printf("\npeak memory (process peak RSS)   %12.2f GB\n", peak_gb);
  return 0;
}

}  // namespace stereo::cli
