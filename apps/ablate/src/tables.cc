// Tables and results files of an ablation run (see ablate.h).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <sstream>

#include "ablate_internal.h"
#include "mini_yaml.h"
#include "stereo/ablate/ablate.h"
#include "stereo/base/error.h"

namespace stereo::ablate {
namespace {

using spec_file::Node;

std::string Exact(double v) {
  if (std::isnan(v)) return "\"nan\"";
  if (std::isinf(v)) return v > 0 ? "\"inf\"" : "\"-inf\"";
  char buffer[40];
  std::snprintf(buffer, sizeof(buffer), "%.17g", v);
  return buffer;
}

std::string Fixed(double v, int digits) {
  if (std::isnan(v)) return "-";
  char buffer[40];
  std::snprintf(buffer, sizeof(buffer), "%.*f", digits, v);
  return buffer;
}

std::string Quote(const std::string& s) {
  std::string out = "\"";
  for (char c : s) {
    if (c == '"' || c == '\\') out += '\\';
    if (c == '\n') { out += "\\n"; continue; }
    out += c;
  }
  return out + "\"";
}

double Number(const Node& node, const std::string& where) {
  if (node.kind != Node::Kind::kScalar) throw FormatError(where + ": expected a number");
  if (node.scalar == "nan") return NAN;
  if (node.scalar == "inf") return INFINITY;
  if (node.scalar == "-inf") return -INFINITY;
  char* end = nullptr;
  const double v = std::strtod(node.scalar.c_str(), &end);
  if (node.scalar.empty() || *end != '\0') throw FormatError(where + ": '" + node.scalar + "' is not a number");
  return v;
}

CellResult CellFromNode(const Node& node, const std::string& where) {
  if (node.kind != Node::Kind::kMap) throw FormatError(where + ": a cell must be an object");
  auto get = [&](const char* key) -> const Node& {
    const Node* n = node.Find(key);
    if (n == nullptr) throw FormatError(where + ": cell without '" + key + "'");
    return *n;
  };
  CellResult c;
  c.row = get("row").scalar;
  c.dataset = get("dataset").scalar;
  c.scene = get("scene").scalar;
  c.key = get("key").scalar;
  c.epe = Number(get("epe"), where);
  c.bad1 = Number(get("bad1"), where);
  c.bad2 = Number(get("bad2"), where);
  c.bad3 = Number(get("bad3"), where);
  c.d1 = Number(get("d1"), where);
  c.seconds = node.Find("seconds") ? Number(*node.Find("seconds"), where) : NAN;
  c.peak_mib = node.Find("peak_mib") ? Number(*node.Find("peak_mib"), where) : NAN;
  return c;
}

std::string ReadText(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw IoError("cannot read '" + path + "'");
  std::ostringstream buffer;
  buffer << in.rdbuf();
  return buffer.str();
}

struct Column {
  const char* name;
  double CellResult::*field;
  bool timing;
};
const Column kColumns[] = {
    {"EPE", &CellResult::epe, false},       {"bad-1", &CellResult::bad1, false},
    {"bad-2", &CellResult::bad2, false},    {"bad-3", &CellResult::bad3, false},
    {"D1-all", &CellResult::d1, false},     {"time_s", &CellResult::seconds, true},
    {"peak_MiB", &CellResult::peak_mib, true},
};

// Mean over the defined values.
double Mean(const std::vector<double>& values) {
  double sum = 0;
  size_t n = 0;
  for (double v : values) {
    if (std::isfinite(v)) { sum += v; ++n; }
  }
  return n ? sum / static_cast<double>(n) : NAN;
}

struct Summary {
  std::vector<std::string> datasets;  // sorted, then "mean"
  // (dataset, row) -> column values, and the scene count
  std::map<std::pair<std::string, std::string>, std::vector<double>> values;
  std::map<std::pair<std::string, std::string>, size_t> scenes;
};

Summary Summarize(const AblateRun& run) {
  Summary s;
  std::map<std::pair<std::string, std::string>, std::vector<const CellResult*>> groups;
  for (const CellResult& c : run.cells) {
    groups[{c.dataset, c.row}].push_back(&c);
    if (std::find(s.datasets.begin(), s.datasets.end(), c.dataset) == s.datasets.end()) s.datasets.push_back(c.dataset);
  }
  std::sort(s.datasets.begin(), s.datasets.end());
  for (const auto& [key, cells] : groups) {
    std::vector<double> values;
    for (const Column& col : kColumns) {
      std::vector<double> v;
      for (const CellResult* c : cells) v.push_back(c->*col.field);
      values.push_back(Mean(v));
    }
    s.values[key] = values;
    s.scenes[key] = cells.size();
  }
  // The headline: mean of the per-dataset means.
  for (const std::string& row : run.rows) {
    std::vector<double> values;
    size_t n = 0;
    for (size_t i = 0; i < std::size(kColumns); ++i) {
      std::vector<double> v;
      for (const std::string& d : s.datasets) {
        auto it = s.values.find({d, row});
        if (it != s.values.end()) v.push_back(it->second[i]);
      }
      values.push_back(Mean(v));
    }
    for (const std::string& d : s.datasets) n += s.scenes.count({d, row}) ? s.scenes[{d, row}] : 0;
    if (n == 0) continue;
    s.values[{"mean", row}] = values;
    s.scenes[{"mean", row}] = n;
  }
  if (s.datasets.size() > 1) s.datasets.push_back("mean");  // one dataset: its table is the mean
  return s;
}

}  // namespace

namespace internal {

std::string CellJson(const CellResult& c, bool timing) {
  std::string out = "{\"row\": " + Quote(c.row) + ", \"dataset\": " + Quote(c.dataset) + ", \"scene\": " +
                    Quote(c.scene) + ", \"key\": " + Quote(c.key) + ", \"epe\": " + Exact(c.epe) +
                    ", \"bad1\": " + Exact(c.bad1) + ", \"bad2\": " + Exact(c.bad2) + ", \"bad3\": " +
                    Exact(c.bad3) + ", \"d1\": " + Exact(c.d1);
  if (timing) out += ", \"seconds\": " + Exact(c.seconds) + ", \"peak_mib\": " + Exact(c.peak_mib);
  return out + "}";
}

CellResult ReadCellFile(const std::string& path) {
  const std::string text = ReadText(path);
  return CellFromNode(spec_file::ParseJson(text, path), "'" + path + "'");
}

void SortCells(AblateRun* run) {
  std::map<std::string, size_t> order;
  for (size_t i = 0; i < run->rows.size(); ++i) order.emplace(run->rows[i], i);
  std::stable_sort(run->cells.begin(), run->cells.end(), [&](const CellResult& a, const CellResult& b) {
    if (a.dataset != b.dataset) return a.dataset < b.dataset;
    if (order[a.row] != order[b.row]) return order[a.row] < order[b.row];
    return a.scene < b.scene;
  });
}

}  // namespace internal

AblateRun MergeAblations(const std::vector<AblateRun>& runs) {
  AblateRun out;
  std::map<std::pair<std::string, std::string>, size_t> seen;  // -> index in out.cells
  for (const AblateRun& run : runs) {
    for (const std::string& row : run.rows) {
      if (std::find(out.rows.begin(), out.rows.end(), row) == out.rows.end()) out.rows.push_back(row);
    }
    for (const CellResult& c : run.cells) {
      auto it = seen.find({c.row, c.scene});
      if (it != seen.end()) {
        if (internal::CellJson(out.cells[it->second], false) != internal::CellJson(c, false)) {
          throw FormatError("merge: results for '" + c.row + "' on '" + c.scene + "' disagree between files");
        }
        continue;
      }
      seen[{c.row, c.scene}] = out.cells.size();
      out.cells.push_back(c);
    }
  }
  internal::SortCells(&out);
  return out;
}

std::string RenderAblation(const AblateRun& run, TableFormat format, bool timing) {
  const Summary s = Summarize(run);
  std::vector<const Column*> columns;
  for (const Column& c : kColumns) {
    if (timing || !c.timing) columns.push_back(&c);
  }
  std::string out;
  if (format == TableFormat::kMarkdown) {
    for (const std::string& d : s.datasets) {
      out += d == "mean" ? "### mean over datasets (each dataset's mean counts once)\n\n" : "### " + d + "\n\n";
      out += "| variant | scenes |";
      for (const Column* c : columns) out += std::string(" ") + c->name + " |";
      out += "\n| --- | --- |";
      for (size_t i = 0; i < columns.size(); ++i) out += " --- |";
      out += "\n";
      for (const std::string& row : run.rows) {
        auto it = s.values.find({d, row});
        if (it == s.values.end()) continue;
        out += "| " + row + " | " + std::to_string(s.scenes.at({d, row})) + " |";
        for (const Column* c : columns) {
          const size_t i = static_cast<size_t>(c - kColumns);
          out += " " + Fixed(it->second[i], c->field == &CellResult::seconds ? 3 : (c->field == &CellResult::peak_mib ? 1 : 3)) + " |";
        }
        out += "\n";
      }
      out += "\n";
    }
    return out;
  }
  if (format == TableFormat::kCsv) {
    out = "dataset,row,metric,value\n";
    for (const std::string& d : s.datasets) {
      for (const std::string& row : run.rows) {
        auto it = s.values.find({d, row});
        if (it == s.values.end()) continue;
        for (const Column* c : columns) {
          std::string quoted = row;
          if (row.find_first_of(",\"") != std::string::npos) quoted = Quote(row);
          out += d + "," + quoted + "," + c->name + "," + Fixed(it->second[static_cast<size_t>(c - kColumns)], 6) + "\n";
        }
      }
    }
    return out;
  }
  out = "{\"format\": \"stereo-ablate-results\", \"version\": 1,\n \"rows\": [";
  for (size_t i = 0; i < run.rows.size(); ++i) out += (i ? ", " : "") + Quote(run.rows[i]);
  out += "],\n \"cells\": [";
  for (size_t i = 0; i < run.cells.size(); ++i) out += std::string(i ? ",\n  " : "\n  ") + internal::CellJson(run.cells[i], timing);
  out += "],\n \"summary\": [";
  bool first = true;
  for (const std::string& d : s.datasets) {
    for (const std::string& row : run.rows) {
      auto it = s.values.find({d, row});
      if (it == s.values.end()) continue;
      out += std::string(first ? "\n  " : ",\n  ") + "{\"dataset\": " + Quote(d) + ", \"row\": " + Quote(row) +
             ", \"scenes\": " + std::to_string(s.scenes.at({d, row}));
      for (const Column* c : columns) out += ", " + Quote(c->name) + ": " + Exact(it->second[static_cast<size_t>(c - kColumns)]);
      out += "}";
      first = false;
    }
  }
  out += "]}\n";
  return out;
}

AblateRun ReadAblationResults(const std::string& path) {
  const std::string text = ReadText(path);
  const Node root = spec_file::ParseJson(text, path);
  const std::string where = "'" + path + "'";
  const Node* format = root.kind == Node::Kind::kMap ? root.Find("format") : nullptr;
  if (format == nullptr || format->scalar != "stereo-ablate-results") {
    throw FormatError(where + ": not a stereo ablate results file (format \"stereo-ablate-results\")");
  }
  AblateRun run;
  const Node* rows = root.Find("rows");
  const Node* cells = root.Find("cells");
  if (rows == nullptr || rows->kind != Node::Kind::kSequence || cells == nullptr || cells->kind != Node::Kind::kSequence) {
    throw FormatError(where + ": expected 'rows' and 'cells' sequences");
  }
  for (const Node& r : rows->items) run.rows.push_back(r.scalar);
  for (const Node& c : cells->items) run.cells.push_back(CellFromNode(c, where));
  internal::SortCells(&run);
  return run;
}

}  // namespace stereo::ablate
