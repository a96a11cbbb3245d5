// YAML/JSON spec files (schema in spec.h), read with cv::FileStorage from memory so that a YAML
// file without OpenCV's "%YAML:1.0" header line is accepted too.
#include <cctype>
#include <cstdio>
#include <fstream>
#include <sstream>

#include <opencv2/core.hpp>

#include "stereo/core/spec.h"

namespace stereo {
namespace {

std::string Lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

std::string Extension(const std::string& path) {
  const size_t slash = path.find_last_of('/');
  const size_t dot = path.find_last_of('.');
  if (dot == std::string::npos || (slash != std::string::npos && dot < slash)) return "";
  return Lower(path.substr(dot));
}

std::string Stem(const std::string& path) {
  const size_t slash = path.find_last_of('/');
  std::string base = slash == std::string::npos ? path : path.substr(slash + 1);
  const size_t dot = base.find_last_of('.');
  return dot == std::string::npos || dot == 0 ? base : base.substr(0, dot);
}

// A scalar node as the text grammar would spell it.
bool ScalarText(const cv::FileNode& node, std::string* text) {
  if (node.isInt()) { *text = std::to_string(static_cast<int>(node)); return true; }
  if (node.isReal()) {
    char buffer[64];
    std::snprintf(buffer, sizeof(buffer), "%.9g", static_cast<double>(node));
    *text = buffer;
    return true;
  }
  if (node.isString()) { *text = static_cast<std::string>(node); return true; }
  return false;
}

std::optional<int> ReadRangeKey(const cv::FileNode& root, const char* key, const std::string& path) {
  const cv::FileNode node = root[key];
  if (node.empty() || node.isNone()) return std::nullopt;
  if (!node.isInt()) throw FormatError("'" + path + "': '" + key + "' must be an integer");
  return static_cast<int>(node);
}

}  // namespace

static PipelineSpec LoadPipelineSpecFileUnguarded(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw IoError("cannot open pipeline spec file '" + path + "'");
  std::stringstream buffer;
  buffer << in.rdbuf();
  std::string content = buffer.str();
  const std::string ext = Extension(path);
  int flags = cv::FileStorage::READ | cv::FileStorage::MEMORY;
  if (ext == ".json") {
    flags |= cv::FileStorage::FORMAT_JSON;
  } else if (ext == ".yaml" || ext == ".yml") {
    flags |= cv::FileStorage::FORMAT_YAML;
    if (content.compare(0, 5, "%YAML") != 0) content = "%YAML:1.0\n" + content;
  } else {
    throw InvalidArgument("pipeline spec file '" + path + "' must end in .yaml, .yml or .json");
  }
  if (content.find_first_not_of(" \t\r\n") == std::string::npos) {
    throw FormatError("'" + path + "' is empty; expected a map with a 'stages' list");
  }

  cv::FileStorage storage;
  try {
    storage.open(content, flags);
  } catch (const cv::Exception& e) {
    throw FormatError("'" + path + "' is not valid " + (ext == ".json" ? "JSON" : "YAML") + ": " + e.err);
  }
  if (!storage.isOpened()) throw FormatError("'" + path + "' could not be parsed");
  const cv::FileNode root = storage.root();
  if (!root.isMap()) throw FormatError("'" + path + "': top level must be a map with a 'stages' list");
  for (auto it = root.begin(); it != root.end(); ++it) {
    const std::string key = (*it).name();
    if (key != "stages" && key != "min_disp" && key != "max_disp") {
      throw FormatError("'" + path + "': unknown key '" + key + "' (expected stages, min_disp, max_disp)");
    }
  }

  const cv::FileNode stages = root["stages"];
  PipelineSpec parsed;
  try {
    if (stages.isString()) {
      parsed = ParsePipelineSpec(static_cast<std::string>(stages));
    } else if (stages.isSeq()) {
      PipelineSpec built;
      int index = 0;
      for (auto it = stages.begin(); it != stages.end(); ++it, ++index) {
        const cv::FileNode element = *it;
        const std::string where = "'" + path + "': stages[" + std::to_string(index) + "]";
        StageSpec stage;
        if (element.isString()) {
          stage.name = static_cast<std::string>(element);
        } else if (element.isMap() && element.size() == 1) {
          const cv::FileNode options = *element.begin();
          stage.name = options.name();
          if (options.isMap()) {
            for (auto o = options.begin(); o != options.end(); ++o) {
              std::string value;
              if (!ScalarText(*o, &value)) {
                throw FormatError(where + " ('" + stage.name + "'): option '" + (*o).name() +
                                  "' must be a number, string or boolean");
              }
              stage.options.emplace_back((*o).name(), value);
            }
          } else if (!options.isNone() && !(options.isSeq() && options.size() == 0)) {
            throw FormatError(where + " ('" + stage.name + "'): options must be a map {key: value, ...}");
          }
        } else {
          throw FormatError(where + " must be a stage name or a one-key map {name: {option: value}}");
        }
        built.stages.push_back(std::move(stage));
      }
      if (built.stages.empty()) throw FormatError("'" + path + "': 'stages' is empty");
      // Re-parse the canonical text so that every stage and option has a span to point at.
      parsed = ParsePipelineSpec(built.ToString());
    } else {
      throw FormatError("'" + path + "': missing 'stages' (a list of stages or a text spec)");
    }
  } catch (const SpecError& e) {
    throw SpecError(e.message(), e.text(), e.span(), path);
  }
  parsed.source = path;
  parsed.name = Stem(path);
  parsed.min_disparity = ReadRangeKey(root, "min_disp", path);
  parsed.max_disparity = ReadRangeKey(root, "max_disp", path);
  if (parsed.min_disparity && parsed.max_disparity && *parsed.max_disparity <= *parsed.min_disparity) {
    throw FormatError("'" + path + "': max_disp (" + std::to_string(*parsed.max_disparity) +
                      ") must be greater than min_disp (" + std::to_string(*parsed.min_disparity) +
                      "); the range is [min_disp, max_disp)");
  }
  return parsed;
}

PipelineSpec LoadPipelineSpecFile(const std::string& path) {
  // cv::FileStorage throws more than cv::Exception on malformed input (fuzzing found
  // std::length_error from its YAML reader for "{ :w9 }"), and from node accessors too; whatever
  // escapes is a file-format problem of this file, never a crash.
  try {
    return LoadPipelineSpecFileUnguarded(path);
  } catch (const Error&) {
    throw;
  } catch (const cv::Exception& e) {
    throw FormatError("'" + path + "' could not be parsed: " + e.err);
  } catch (const std::exception& e) {
    throw FormatError("'" + path + "' could not be parsed (the YAML/JSON reader failed: " +
                      std::string(e.what()) + ")");
  }
}

}  // namespace stereo
