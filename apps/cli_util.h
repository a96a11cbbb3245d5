// Helpers shared by the subcommands: output path checks, pipeline resolution, formatting.
#pragma once

#include <cstddef>
#include <functional>
#include <optional>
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
// CheckInputFile, then a cheap look at the safetensors framing (8-byte little-endian header
// length, a JSON header starting with '{' that fits the file), so that a wrong --weights fails
// before any work instead of deep inside a learned stage. Throws FormatError naming the file.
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

// Lower-case extension with the dot ("" if none).
std::string FileExtension(const std::string& path);

// -p argument (preset, file or text; empty = the default preset) -> spec.
PipelineSpec ResolveSpecArgument(const std::string& argument);

// The disparity range: flags override the spec, which overrides [0, 64).
void ResolveRange(const PipelineSpec& spec, const std::optional<int>& min_flag,
                  const std::optional<int>& max_flag, int* min_disparity, int* max_disparity);

// "12.3 MiB"
std::string FormatBytes(size_t bytes);

// Median of a non-empty list.
double Median(std::vector<double> values);

}  // namespace stereo::cli
