#include "cli_util.h"

#include <algorithm>
#include <chrono>
#include <cctype>
#include <cerrno>
#include <cstdio>
#include <cstdint>
#include <cstring>

#include <sys/stat.h>
#include <unistd.h>

#include <tbb/info.h>

#include "flags.h"
#include "stereo/base/error.h"
#include "stereo/nn/safetensors.h"
#include "stereo/stages/builtin.h"

namespace stereo::cli {

std::string FileExtension(const std::string& path) {
  const size_t slash = path.find_last_of('/');
  const size_t dot = path.find_last_of('.');
  if (dot == std::string::npos || (slash != std::string::npos && dot < slash)) return "";
  std::string ext = path.substr(dot);
  for (char& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return ext;
}

void CheckOutputPath(const std::string& path, const std::vector<std::string>& extensions,
                     const std::string& flag) {
  const std::string ext = FileExtension(path);
  if (std::find(extensions.begin(), extensions.end(), ext) == extensions.end()) {
    std::string list;
    for (const auto& e : extensions) list += (list.empty() ? "" : " or ") + e;
    throw InvalidArgument(flag + " '" + path + "': the file name must end in " + list);
  }
  const size_t slash = path.find_last_of('/');
  const std::string dir = slash == std::string::npos ? "." : (slash == 0 ? "/" : path.substr(0, slash));
  struct stat info {};
  if (stat(dir.c_str(), &info) != 0) {
    throw IoError(flag + " '" + path + "': directory '" + dir + "' does not exist");
  }
  if (!S_ISDIR(info.st_mode)) throw IoError(flag + " '" + path + "': '" + dir + "' is not a directory");
  if (access(dir.c_str(), W_OK) != 0) {
    throw IoError(flag + " '" + path + "': directory '" + dir + "' is not writable");
  }
  if (stat(path.c_str(), &info) == 0 && S_ISDIR(info.st_mode)) {
    throw IoError(flag + " '" + path + "' is a directory");
  }
}

void CheckInputFile(const std::string& path, const std::string& what) {
  struct stat info {};
  if (stat(path.c_str(), &info) != 0) {
    throw IoError("cannot open " + what + " '" + path + "': " + std::strerror(errno));
  }
  if (!S_ISREG(info.st_mode)) throw IoError(what + " '" + path + "' is not a regular file");
  if (access(path.c_str(), R_OK) != 0) throw IoError(what + " '" + path + "' is not readable");
}

void CheckWeightsFile(const std::string& path) {
  CheckInputFile(path, "weights file");
  try {
    nn::ReadSafetensorsIndex(path);  // the loader's own checks, without reading the tensors
  } catch (const FormatError& e) {
    throw FormatError("weights file '" + path + "' is not a safetensors file the loader accepts: " + e.what());
  }
}

void WriteOutputs(const std::vector<OutputWrite>& writes) {
  std::vector<std::string> created;
  try {
    for (const OutputWrite& w : writes) {
      struct stat info {};
      const bool existed = stat(w.path.c_str(), &info) == 0;
      w.write();
      if (!existed) created.push_back(w.path);
    }
  } catch (...) {
    for (const std::string& path : created) std::remove(path.c_str());
    throw;
  }
}

void CheckCreatableDirectory(const std::string& path, const std::string& flag) {
  std::string current = path;
  while (current.size() > 1 && current.back() == '/') current.pop_back();
  for (;;) {
    struct stat info {};
    if (stat(current.c_str(), &info) == 0) {
      if (!S_ISDIR(info.st_mode)) throw IoError(flag + " '" + path + "': '" + current + "' is not a directory");
      if (access(current.c_str(), W_OK) != 0) {
        throw IoError(flag + " '" + path + "': directory '" + current + "' is not writable");
      }
      return;
    }
    const size_t slash = current.find_last_of('/');
    if (slash == std::string::npos) {
      current = ".";
    } else {
      current = slash == 0 ? "/" : current.substr(0, slash);
    }
  }
}

void MakeDirectories(const std::string& path) {
  std::string current;
  size_t start = 0;
  while (start <= path.size()) {
    const size_t slash = path.find('/', start);
    const size_t end = slash == std::string::npos ? path.size() : slash;
    current = path.substr(0, end);
    if (!current.empty()) {
      struct stat info {};
      if (stat(current.c_str(), &info) != 0) {
        if (mkdir(current.c_str(), 0777) != 0 && errno != EEXIST) {
          throw IoError("cannot create directory '" + current + "': " + std::strerror(errno));
        }
      } else if (!S_ISDIR(info.st_mode)) {
        throw IoError("'" + current + "' exists and is not a directory");
      }
    }
    if (slash == std::string::npos) break;
    start = slash + 1;
  }
}

namespace {

// "a/./b//c" -> "a/b/c"; relative paths are made absolute against the working directory.
std::string NormalPath(const std::string& path) {
  std::string full = path;
  if (full.empty() || full[0] != '/') {
    char cwd[4096];
    if (getcwd(cwd, sizeof(cwd)) != nullptr) full = std::string(cwd) + "/" + full;
  }
  std::vector<std::string> parts;
  size_t start = 0;
  while (start <= full.size()) {
    size_t slash = full.find('/', start);
    if (slash == std::string::npos) slash = full.size();
    const std::string part = full.substr(start, slash - start);
    if (part == "..") {
      if (!parts.empty()) parts.pop_back();
    } else if (!part.empty() && part != ".") {
      parts.push_back(part);
    }
    start = slash + 1;
  }
  std::string out;
  for (const std::string& part : parts) out += "/" + part;
  return out.empty() ? "/" : out;
}

bool SameFile(const std::string& a, const std::string& b) {
  if (NormalPath(a) == NormalPath(b)) return true;
  struct stat sa {}, sb {};
  return stat(a.c_str(), &sa) == 0 && stat(b.c_str(), &sb) == 0 && sa.st_dev == sb.st_dev && sa.st_ino == sb.st_ino;
}

}  // namespace

void CheckDistinctPaths(const std::vector<NamedPath>& outputs, const std::vector<NamedPath>& inputs) {
  for (size_t i = 0; i < outputs.size(); ++i) {
    if (outputs[i].second.empty()) continue;
    for (const NamedPath& input : inputs) {
      if (!input.second.empty() && SameFile(outputs[i].second, input.second)) {
        throw UsageError(outputs[i].first + " '" + outputs[i].second + "' is the " + input.first +
                         " input: writing it would overwrite that file; choose another output path");
      }
    }
    for (size_t j = 0; j < i; ++j) {
      if (!outputs[j].second.empty() && SameFile(outputs[i].second, outputs[j].second)) {
        throw UsageError(outputs[j].first + " and " + outputs[i].first + " both name '" + outputs[i].second +
                         "': one output would overwrite the other; give them different paths");
      }
    }
  }
}

int CheckThreads(int requested, bool quiet) {
  const int cores = tbb::info::default_concurrency();
  if (requested == 0 || requested < -1) {
    throw UsageError("--threads: expected -1 (all cores) or a count from 1 (this machine has " + std::to_string(cores) +
                     " cores), got " + std::to_string(requested));
  }
  if (requested > cores) {
    if (!quiet) {
      std::fprintf(stderr, "note: --threads %d is more than the %d cores available; using %d\n", requested, cores,
                   cores);
    }
    return cores;
  }
  return requested;
}

namespace {
double NowSeconds() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}
}  // namespace

ProgressBar::ProgressBar(std::string label, bool enabled)
    : label_(std::move(label)), active_(enabled && isatty(fileno(stderr)) != 0), start_s_(NowSeconds()) {}

ProgressBar::~ProgressBar() { Finish(); }

std::function<void(double)> ProgressBar::callback() {
  if (!active_) return {};
  return [this](double fraction) { Draw(fraction); };
}

void ProgressBar::Draw(double fraction) {
  const double now = NowSeconds();
  if (now - last_draw_s_ < 0.1 && fraction < 1.0) return;
  last_draw_s_ = now;
  const int width = 30;
  const double f = std::min(1.0, std::max(0.0, fraction));
  const int filled = static_cast<int>(width * f);
  std::fprintf(stderr, "\r%s [%s%s] %3d%%  %.1f s", label_.c_str(), std::string(filled, '#').c_str(),
               std::string(width - filled, ' ').c_str(), static_cast<int>(100.0 * f + 0.5), now - start_s_);
  std::fflush(stderr);
  drawn_ = true;
}

void ProgressBar::Finish() {
  if (!drawn_) return;
  std::fprintf(stderr, "\r%s\r", std::string(label_.size() + 50, ' ').c_str());
  std::fflush(stderr);
  drawn_ = false;
}

int EffectiveThreads(int checked) { return checked > 0 ? checked : tbb::info::default_concurrency(); }

PipelineSpec ResolveSpecArgument(const std::string& argument) {
  RegisterBuiltinStages();
  return ResolvePipelineSpec(argument.empty() ? DefaultPresetName() : argument);
}

void ResolveRange(const PipelineSpec& spec, const std::optional<int>& min_flag,
                  const std::optional<int>& max_flag, int* min_disparity, int* max_disparity) {
  *min_disparity = min_flag.value_or(spec.min_disparity.value_or(0));
  *max_disparity = max_flag.value_or(spec.max_disparity.value_or(64));
  if (*max_disparity <= *min_disparity) {
    throw InvalidArgument("disparity range [" + std::to_string(*min_disparity) + ", " +
                          std::to_string(*max_disparity) +
                          ") is empty: --max-disp (exclusive) must be greater than --min-disp");
  }
}

int DefaultMaxDisparity(int image_width) {
  const int multiple_of_16 = (image_width / 8 + 15) / 16 * 16;
  return std::min(image_width, std::clamp(multiple_of_16, 16, 256));
}

std::string FormatBytes(size_t bytes) {
  char buffer[64];
  const double mib = static_cast<double>(bytes) / (1024.0 * 1024.0);
  std::snprintf(buffer, sizeof(buffer), "%.1f MiB", mib);
  return buffer;
}

double Median(std::vector<double> values) {
  std::sort(values.begin(), values.end());
  const size_t n = values.size();
  return n % 2 == 1 ? values[n / 2] : 0.5 * (values[n / 2 - 1] + values[n / 2]);
}

}  // namespace stereo::cli
