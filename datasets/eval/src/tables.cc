// Markdown / CSV / JSON rendering of eval results.
#include <algorithm>
#include <cmath>
#include <cstdio>

#include "results_json.h"
#include "stereo/base/json.h"
#include "stereo/eval/eval.h"

namespace stereo::eval {
namespace {

std::string Cell(double v) {
  if (std::isnan(v)) return "n/a";
  if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
  char buffer[64];
  std::snprintf(buffer, sizeof(buffer), "%.3f", v);
  return buffer;
}

// Metric columns of one dataset in the scenes' order: a column first seen in a later scene
// goes right after the column that precedes it there (e.g. KITTI 2012's Out2_noc before
// Out2_all even when the first frame has no disp_noc).
std::vector<std::string> Columns(const EvalRun& run, const std::string& dataset) {
  std::vector<std::string> columns;
  for (const SceneResult& r : run.results) {
    if (r.dataset != dataset) continue;
    auto insert_at = columns.begin();
    for (const auto& m : r.metrics) {
      auto found = std::find(columns.begin(), columns.end(), m.first);
      if (found == columns.end()) found = columns.insert(insert_at, m.first);
      insert_at = found + 1;
    }
  }
  columns.push_back("time_s");
  return columns;
}

std::string Lookup(const std::vector<std::pair<std::string, double>>& metrics, const std::string& name) {
  for (const auto& m : metrics) if (m.first == name) return Cell(m.second);
  return "-";
}

// The benchmark's own conventions, printed under a dataset's heading ("" = none to state).
std::string DatasetNote(const std::string& dataset) {
  if (dataset == "middlebury2014") {
    return "bad-t, avgerr and rms in full-resolution pixels, as on the MiddEval3 website: errors at H are "
           "x2, at Q x4 (trainingQ bad2.0 = error > 0.5 Q px); invalid estimates count as bad, not in avgerr/rms.";
  }
  if (dataset == "kitti2012") {
    return "KITTI 2012 devkit: OutN = % of GT pixels with error > N px (no 5% rule), Avg = mean error (px), "
           "after the devkit's background interpolation; _noc = disp_noc pixels; D1_all = the KITTI 2015 rule.";
  }
  if (dataset == "kitti2015") {
    return "KITTI 2015 devkit: D1 = % of GT pixels with error > 3 px and > 5% of the GT, after the devkit's "
           "background interpolation; _noc = disp_noc_0 pixels; bg/fg by obj_map.";
  }
  return "";
}

std::string MarkdownRow(const std::vector<std::string>& cells) {
  std::string out = "|";
  for (const auto& c : cells) out += " " + c + " |";
  return out + "\n";
}

std::string Markdown(const EvalRun& run) {
  const std::vector<SummaryRow> summary = Summarize(run);
  std::vector<std::string> datasets;
  for (const SceneResult& r : run.results) {
    if (std::find(datasets.begin(), datasets.end(), r.dataset) == datasets.end()) datasets.push_back(r.dataset);
  }
  std::string out;
  for (const std::string& dataset : datasets) {
    const std::vector<std::string> columns = Columns(run, dataset);
    std::vector<std::string> header = {"pipeline", "scene"};
    header.insert(header.end(), columns.begin(), columns.end());
    const std::string note = DatasetNote(dataset);
    out += "### " + dataset + ": per scene\n\n" + (note.empty() ? "" : note + "\n\n") + MarkdownRow(header);
    out += MarkdownRow(std::vector<std::string>(header.size(), "---"));
    for (const SceneResult& r : run.results) {
      if (r.dataset != dataset) continue;
      std::vector<std::string> cells = {r.pipeline, r.scene};
      for (size_t c = 0; c + 1 < columns.size(); ++c) cells.push_back(Lookup(r.metrics, columns[c]));
      cells.push_back(Cell(r.seconds));
      out += MarkdownRow(cells);
    }
    std::vector<std::string> summary_header = {"pipeline", "scenes"};
    summary_header.insert(summary_header.end(), columns.begin(), columns.end());
    out += "\n### " + dataset + ": summary (mean over scenes)\n\n" + MarkdownRow(summary_header);
    out += MarkdownRow(std::vector<std::string>(summary_header.size(), "---"));
    for (const SummaryRow& row : summary) {
      if (row.dataset != dataset) continue;
      std::vector<std::string> cells = {row.pipeline, std::to_string(row.num_scenes)};
      for (const std::string& c : columns) cells.push_back(Lookup(row.metrics, c));
      out += MarkdownRow(cells);
    }
    out += "\n";
  }
  return out;
}

std::string CsvField(const std::string& s) {
  if (s.find_first_of(",\"\n") == std::string::npos) return s;
  std::string out = "\"";
  for (char c : s) {
    if (c == '"') out += '"';
    out += c;
  }
  return out + "\"";
}

std::string CsvNumber(double v) {
  if (std::isnan(v)) return "nan";
  char buffer[64];
  std::snprintf(buffer, sizeof(buffer), "%.6f", v);
  return buffer;
}

std::string Csv(const EvalRun& run) {
  std::string out = "table,dataset,pipeline,scene,metric,value\n";
  for (const SceneResult& r : run.results) {
    const std::string prefix = "scene," + CsvField(r.dataset) + "," + CsvField(r.pipeline) + "," + CsvField(r.scene) + ",";
    for (const auto& m : r.metrics) out += prefix + CsvField(m.first) + "," + CsvNumber(m.second) + "\n";
    out += prefix + "time_s," + CsvNumber(r.seconds) + "\n";
  }
  for (const SummaryRow& row : Summarize(run)) {
    const std::string prefix = "summary," + CsvField(row.dataset) + "," + CsvField(row.pipeline) + ",,";
    out += prefix + "scenes," + std::to_string(row.num_scenes) + "\n";
    for (const auto& m : row.metrics) out += prefix + CsvField(m.first) + "," + CsvNumber(m.second) + "\n";
  }
  return out;
}

std::string Json(const EvalRun& run) {
  std::string out = ResultsJsonBody(run) + ",\n \"summary\": [";
  const std::vector<SummaryRow> summary = Summarize(run);
  for (size_t i = 0; i < summary.size(); ++i) {
    const SummaryRow& row = summary[i];
    out += std::string(i ? "," : "") + "\n  {\"dataset\": " + json::Quote(row.dataset) + ", \"pipeline\": " +
           json::Quote(row.pipeline) + ", \"scenes\": " + std::to_string(row.num_scenes) + ", \"metrics\": {";
    for (size_t m = 0; m < row.metrics.size(); ++m) {
      out += (m ? ", " : "") + json::Quote(row.metrics[m].first) + ": " + json::Number(row.metrics[m].second);
    }
    out += "}}";
  }
  return out + "]}\n";
}

}  // namespace

std::string RenderTables(const EvalRun& run, TableFormat format) {
  EvalRun sorted = run;
  SortResults(&sorted);
  switch (format) {
    case TableFormat::kCsv: return Csv(sorted);
    case TableFormat::kJson: return Json(sorted);
    case TableFormat::kMarkdown: break;
  }
  return Markdown(sorted);
}

}  // namespace stereo::eval
