// Result records: sorting, summaries, the JSON results document, merging shards.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <sstream>

#include "results_json.h"
#include "stereo/base/error.h"
#include "stereo/base/json.h"
#include "stereo/eval/eval.h"

namespace stereo::eval {
namespace {

size_t IndexOf(const std::vector<std::string>& list, const std::string& value) {
  return static_cast<size_t>(std::find(list.begin(), list.end(), value) - list.begin());
}

double ReadNumber(const json::Value* node, const std::string& what, const std::string& path) {
  double value = 0.0;
  if (node == nullptr || !json::ReadNumber(*node, &value)) {
    throw FormatError("'" + path + "': " + what + " must be a number (or \"nan\"/\"inf\")");
  }
  return value;
}

std::string ReadString(const json::Value* node, const std::string& what, const std::string& path) {
  if (node == nullptr || !node->IsString()) throw FormatError("'" + path + "': " + what + " must be a string");
  return node->string;
}

bool SameNumber(double a, double b) { return (std::isnan(a) && std::isnan(b)) || a == b; }

}  // namespace

void SortResults(EvalRun* run) {
  std::stable_sort(run->results.begin(), run->results.end(), [run](const SceneResult& a, const SceneResult& b) {
    if (a.dataset != b.dataset) return a.dataset < b.dataset;
    const size_t pa = IndexOf(run->pipelines, a.pipeline), pb = IndexOf(run->pipelines, b.pipeline);
    if (pa != pb) return pa < pb;
    return a.scene < b.scene;
  });
}

std::vector<SummaryRow> Summarize(const EvalRun& run) {
  EvalRun sorted = run;
  SortResults(&sorted);
  std::vector<SummaryRow> rows;
  std::vector<std::vector<size_t>> counts;  // per row, per metric: scenes where it is defined
  for (const SceneResult& r : sorted.results) {
    if (rows.empty() || rows.back().dataset != r.dataset || rows.back().pipeline != r.pipeline) {
      rows.push_back({r.dataset, r.pipeline, 0, {}});
      counts.emplace_back();
    }
    SummaryRow& row = rows.back();
    ++row.num_scenes;
    std::vector<std::pair<std::string, double>> values = r.metrics;
    values.emplace_back("time_s", r.seconds);
    for (const auto& [name, value] : values) {
      auto it = std::find_if(row.metrics.begin(), row.metrics.end(), [&](const auto& m) { return m.first == name; });
      if (it == row.metrics.end()) {
        row.metrics.emplace_back(name, 0.0);
        counts.back().push_back(0);
        it = row.metrics.end() - 1;
      }
      if (!std::isnan(value)) {
        it->second += value;
        ++counts.back()[static_cast<size_t>(it - row.metrics.begin())];
      }
    }
  }
  for (size_t i = 0; i < rows.size(); ++i) {
    for (size_t m = 0; m < rows[i].metrics.size(); ++m) {
      double& v = rows[i].metrics[m].second;
      v = counts[i][m] == 0 ? std::nan("") : v / static_cast<double>(counts[i][m]);
    }
  }
  return rows;
}

std::string ResultsJsonBody(const EvalRun& run) {
  std::string out = "{\"format\": \"stereo-eval-results\", \"version\": 1,\n \"pipelines\": [";
  for (size_t i = 0; i < run.pipelines.size(); ++i) out += (i ? ", " : "") + json::Quote(run.pipelines[i]);
  out += "],\n \"specs\": [";
  for (size_t i = 0; i < run.specs.size(); ++i) out += (i ? ", " : "") + json::Quote(run.specs[i]);
  out += "],\n \"weights_hash\": " + json::Quote(run.weights_hash) + ",\n \"results\": [";
  for (size_t i = 0; i < run.results.size(); ++i) {
    const SceneResult& r = run.results[i];
    out += std::string(i ? "," : "") + "\n  {\"pipeline\": " + json::Quote(r.pipeline) + ", \"dataset\": " +
           json::Quote(r.dataset) + ", \"scene\": " + json::Quote(r.scene) + ", \"width\": " + std::to_string(r.width) +
           ", \"height\": " + std::to_string(r.height) + ", \"min_disp\": " + std::to_string(r.min_disparity) +
           ", \"max_disp\": " + std::to_string(r.max_disparity) + ", \"seconds\": " + json::Number(r.seconds) +
           ", \"metrics\": {";
    for (size_t m = 0; m < r.metrics.size(); ++m) {
      out += (m ? ", " : "") + json::Quote(r.metrics[m].first) + ": " + json::Number(r.metrics[m].second);
    }
    out += "}}";
  }
  out += "]";
  return out;
}

std::string ResultsToJson(const EvalRun& run) { return ResultsJsonBody(run) + "}\n"; }

EvalRun ReadResultsFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw IoError("cannot open results file '" + path + "'");
  std::stringstream buffer;
  buffer << in.rdbuf();
  // A results file is ours; anything else gets a message naming the file and what was expected.
  const std::string text = buffer.str();
  const size_t first = text.find_first_not_of(" \t\r\n");
  if (first == std::string::npos || text[first] != '{') {
    throw FormatError("'" + path + "' is not a stereo eval results file: expected a JSON object (written by "
                      "`stereo eval --results`), got " + (first == std::string::npos ? std::string("an empty file")
                                                                                       : "text starting '" + text.substr(first, 20) + "'"));
  }
  json::Value root;
  try {
    root = json::Parse(text);
  } catch (const json::SyntaxError& e) {
    throw FormatError("'" + path + "' is not valid JSON (" + e.detail() + " at byte " + std::to_string(e.offset()) +
                      "); expected a results file written by `stereo eval --results`");
  }
  const json::Value* format = root.Find("format");
  if (format == nullptr || !format->IsString() || format->string != "stereo-eval-results") {
    throw FormatError("'" + path + "' is not a stereo eval results file (written by `stereo eval --results`)");
  }
  EvalRun run;
  const json::Value *pipelines = root.Find("pipelines"), *specs = root.Find("specs"), *results = root.Find("results");
  if (pipelines == nullptr || !pipelines->IsArray() || results == nullptr || !results->IsArray()) {
    throw FormatError("'" + path + "': missing 'pipelines' or 'results'");
  }
  for (const json::Value& p : pipelines->array) run.pipelines.push_back(ReadString(&p, "pipelines[]", path));
  if (specs != nullptr && specs->IsArray()) {
    for (const json::Value& s : specs->array) run.specs.push_back(ReadString(&s, "specs[]", path));
  }
  run.specs.resize(run.pipelines.size());
  if (const json::Value* hash = root.Find("weights_hash")) run.weights_hash = ReadString(hash, "weights_hash", path);
  int index = 0;
  for (const json::Value& node : results->array) {
    const std::string where = "results[" + std::to_string(index++) + "]";
    if (!node.IsObject()) throw FormatError("'" + path + "': " + where + " must be an object");
    SceneResult r;
    r.pipeline = ReadString(node.Find("pipeline"), where + ".pipeline", path);
    r.dataset = ReadString(node.Find("dataset"), where + ".dataset", path);
    r.scene = ReadString(node.Find("scene"), where + ".scene", path);
    r.width = static_cast<int>(ReadNumber(node.Find("width"), where + ".width", path));
    r.height = static_cast<int>(ReadNumber(node.Find("height"), where + ".height", path));
    r.min_disparity = static_cast<int>(ReadNumber(node.Find("min_disp"), where + ".min_disp", path));
    r.max_disparity = static_cast<int>(ReadNumber(node.Find("max_disp"), where + ".max_disp", path));
    r.seconds = ReadNumber(node.Find("seconds"), where + ".seconds", path);
    const json::Value* metrics = node.Find("metrics");
    if (metrics == nullptr || !metrics->IsObject()) throw FormatError("'" + path + "': " + where + ".metrics must be an object");
    for (const auto& [name, value] : metrics->object) {
      r.metrics.emplace_back(name, ReadNumber(&value, where + ".metrics." + name, path));
    }
    if (IndexOf(run.pipelines, r.pipeline) == run.pipelines.size()) {
      throw FormatError("'" + path + "': " + where + " names pipeline '" + r.pipeline + "' not listed in 'pipelines'");
    }
    run.results.push_back(std::move(r));
  }
  return run;
}

EvalRun MergeRuns(const std::vector<EvalRun>& runs) {
  EvalRun merged;
  std::map<std::pair<std::string, std::string>, size_t> where;
  for (const EvalRun& run : runs) {
    if (merged.weights_hash.empty()) merged.weights_hash = run.weights_hash;
    for (size_t i = 0; i < run.pipelines.size(); ++i) {
      if (IndexOf(merged.pipelines, run.pipelines[i]) == merged.pipelines.size()) {
        merged.pipelines.push_back(run.pipelines[i]);
        merged.specs.push_back(i < run.specs.size() ? run.specs[i] : "");
      }
    }
    for (const SceneResult& r : run.results) {
      const auto key = std::make_pair(r.pipeline, r.scene);
      const auto it = where.find(key);
      if (it == where.end()) {
        where[key] = merged.results.size();
        merged.results.push_back(r);
        continue;
      }
      const SceneResult& old = merged.results[it->second];
      bool same = old.metrics.size() == r.metrics.size();
      for (size_t m = 0; same && m < r.metrics.size(); ++m) {
        same = old.metrics[m].first == r.metrics[m].first && SameNumber(old.metrics[m].second, r.metrics[m].second);
      }
      if (!same) {
        throw FormatError("results disagree for pipeline '" + r.pipeline + "' on scene '" + r.scene +
                          "': the merged files come from different runs");
      }
    }
  }
  SortResults(&merged);
  return merged;
}

}  // namespace stereo::eval
