// Helpers shared by the subcommands: output path checks, pipeline resolution, formatting.
#pragma once

#include <cstddef>
#include <functional>
#include <optional>
#include <utility>
#include <string>
#include <vector>

#include "stereo/core/pipeline.h"
#include "stereo/core/spec.h"

namespace stereo::cli {

// Throws IoError unless `path` has one of `extensions` (lower case, with dot) and its directory
// exists and is writable, so a run can fail before it writes anything.
void CheckOutputPath(const std::string& path, const std::vector<std::string>& extensions,
                     const std::string& flag);
// Throws IoError unless `path` is an existing readable file.
void CheckInputFile(const std::string& path, const std::string& what);
// CheckInputFile, then the nn loader's checks of the safetensors length field and header
// (nn::ReadSafetensorsIndex, no tensor data read), so that a wrong --weights fails before any
// work instead of deep inside a learned stage. Throws FormatError naming the file.
void CheckWeightsFile(const std::string& path);
// Output files of one command: each `write` creates its `path` (atomically, see io.h). Runs them in
// order; when one throws (a failure CheckOutputPath could not foresee, e.g. a read-only file
// system seen as writable by root), the files written by the earlier ones are removed again if
// they did not exist before, so a failed command leaves no new output behind. Then rethrows.
struct OutputWrite {
  std::string path;
  std::function<void()> write;
};
void WriteOutputs(const std::vector<OutputWrite>& writes);
// Throws IoError (naming `flag` and the folder at fault) unless `path` is a writable folder or
// could be created: its nearest existing ancestor is a writable folder. Creates nothing, so a
// command that fails later leaves no empty folder behind.
void CheckCreatableDirectory(const std::string& path, const std::string& flag);
// Creates `path` and its parents (like mkdir -p); throws IoError naming the path.
void MakeDirectories(const std::string& path);

// Throws UsageError when two of `outputs`, or an output and one of `inputs`, name the same file
// (same path after normalisation, or the same existing file through another path), e.g.
// "-o 'left.png' is the LEFT input: writing it would overwrite the image". Entries are
// (flag or argument name, path); empty paths are skipped.
using NamedPath = std::pair<std::string, std::string>;
void CheckDistinctPaths(const std::vector<NamedPath>& outputs, const std::vector<NamedPath>& inputs);

// The one --threads rule of every command: -1 = all cores, else 1..; 0 and other negatives are a
// UsageError. A count above the cores available is lowered to them, with a note on stderr unless
// `quiet`. Returns the count to use (-1 stays -1); EffectiveThreads() is what runs.
int CheckThreads(int requested, bool quiet);
int EffectiveThreads(int checked);

// A progress bar on stderr for Context::progress, drawn only when stderr is a terminal and
// `enabled` (so nothing appears with --quiet or when piped), at most every 100 ms. Finish()
// clears the line.
class ProgressBar {
 public:
  ProgressBar(std::string label, bool enabled);
  ~ProgressBar();
  std::function<void(double fraction)> callback();  // empty when the bar is off
  void Finish();

 private:
  void Draw(double fraction);
  std::string label_;
  bool active_ = false, drawn_ = false;
  double last_draw_s_ = -1.0, start_s_ = 0.0;
};

// Lower-case extension with the dot ("" if none).
std::string FileExtension(const std::string& path);

// -p argument (preset, file or text; empty = the default preset) -> spec.
PipelineSpec ResolveSpecArgument(const std::string& argument);

// The disparity range: flags override the spec, which overrides [0, 64).
void ResolveRange(const PipelineSpec& spec, const std::optional<int>& min_flag,
                  const std::optional<int>& max_flag, int* min_disparity, int* max_disparity);

// match's range bound when neither --max-disp nor the spec sets one: width / 8 rounded up to a
// multiple of 16, within [16, 256] (256: what a KITTI PNG holds) and at most the width. E.g.
// 1242 px (KITTI) -> 160, 741 px (Middlebury 2014 Q) -> 96, 384 px (tsukuba) -> 48.
int DefaultMaxDisparity(int image_width);

// "12.3 MiB"
std::string FormatBytes(size_t bytes);

// Median of a non-empty list.
double Median(std::vector<double> values);

}  // namespace stereo::cli
