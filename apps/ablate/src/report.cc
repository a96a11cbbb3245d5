// The HTML report of an ablation run (see ablate.h): one self-contained page.
#include <sys/stat.h>

#include <algorithm>
#include <cstdio>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "stereo/ablate/ablate.h"
#include "stereo/base/atomic_write.h"
#include "stereo/base/error.h"
#include "stereo/core/io.h"

namespace stereo::ablate {
namespace {

std::string Base64(const std::string& bytes) {
  static const char* kTable = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  out.reserve((bytes.size() + 2) / 3 * 4);
  size_t i = 0;
  for (; i + 2 < bytes.size(); i += 3) {
    const uint32_t v = (uint8_t(bytes[i]) << 16) | (uint8_t(bytes[i + 1]) << 8) | uint8_t(bytes[i + 2]);
    for (int s = 18; s >= 0; s -= 6) out += kTable[(v >> s) & 63];
  }
  if (i < bytes.size()) {
    uint32_t v = uint8_t(bytes[i]) << 16;
    if (i + 1 < bytes.size()) v |= uint8_t(bytes[i + 1]) << 8;
    out += kTable[(v >> 18) & 63];
    out += kTable[(v >> 12) & 63];
    out += i + 1 < bytes.size() ? kTable[(v >> 6) & 63] : '=';
    out += '=';
  }
  return out;
}

std::string Escape(const std::string& s) {
  std::string out;
  for (char c : s) {
    if (c == '<') out += "&lt;";
    else if (c == '>') out += "&gt;";
    else if (c == '&') out += "&amp;";
    else if (c == '"') out += "&quot;";
    else out += c;
  }
  return out;
}

std::string Img(const std::string& png, const std::string& alt) {
  return "<img alt=\"" + Escape(alt) + "\" src=\"data:image/png;base64," + Base64(png) + "\">";
}

// The markdown tables of RenderAblation as HTML (### headings and | rows).
std::string TablesHtml(const std::string& markdown) {
  std::istringstream in(markdown);
  std::string line, out;
  bool open = false, header = false;
  while (std::getline(in, line)) {
    if (line.rfind("### ", 0) == 0) {
      out += "<h3>" + Escape(line.substr(4)) + "</h3>\n";
      continue;
    }
    if (line.empty() || line[0] != '|') {
      if (open) out += "</table>\n";
      open = false;
      continue;
    }
    if (line.find("| --- |") == 0) continue;
    if (!open) {
      out += "<table>\n";
      open = header = true;
    }
    out += "<tr>";
    size_t start = 1;
    while (start < line.size()) {
      const size_t bar = line.find('|', start);
      if (bar == std::string::npos) break;
      std::string cell = line.substr(start, bar - start);
      cell = cell.substr(cell.find_first_not_of(' ') == std::string::npos ? 0 : cell.find_first_not_of(' '));
      while (!cell.empty() && cell.back() == ' ') cell.pop_back();
      out += header ? "<th>" + Escape(cell) + "</th>" : "<td>" + Escape(cell) + "</td>";
      start = bar + 1;
    }
    out += "</tr>\n";
    header = false;
  }
  if (open) out += "</table>\n";
  return out;
}

}  // namespace

void WriteReport(const AblateRun& run, const std::string& dir) {
  for (const CellResult& c : run.cells) {
    if (c.disparity_png.empty() || c.error_png.empty() || c.left_png.empty()) {
      throw InvalidArgument("report: cell '" + c.row + "' on '" + c.scene + "' has no images (run with keep_images)");
    }
  }
  std::string html =
      "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>stereo ablate report</title>\n"
      "<style>body{font-family:sans-serif;margin:1em}table{border-collapse:collapse;margin-bottom:1em}"
      "td,th{border:1px solid #bbb;padding:2px 6px;text-align:right}td:first-child,th:first-child{text-align:left}"
      ".row{display:flex;flex-wrap:wrap;gap:8px}.cell{font-size:12px;text-align:center}"
      ".cell img{display:block;max-width:400px}.sampling{max-width:400px}</style></head><body>\n"
      "<h1>stereo ablate report</h1>\n<p id=\"check\">images: not checked</p>\n<h2>Tables</h2>\n";
  html += TablesHtml(RenderAblation(run, TableFormat::kMarkdown, true));
  html += "<h2>Scenes</h2>\n<p>Per scene: the left image, then for every row the colourised disparity "
          "(searched range; black = invalid) above its error map (blue = good, red = above 2 px, "
          "black = no ground truth, white = no estimate).</p>\n";
  std::vector<std::string> scenes;
  std::map<std::string, std::vector<const CellResult*>> by_scene;
  for (const CellResult& c : run.cells) {
    if (by_scene[c.scene].empty()) scenes.push_back(c.scene);
    by_scene[c.scene].push_back(&c);
  }
  std::map<std::string, size_t> order;
  for (size_t i = 0; i < run.rows.size(); ++i) order[run.rows[i]] = i;
  for (const std::string& scene : scenes) {
    std::vector<const CellResult*>& cells = by_scene[scene];
    std::stable_sort(cells.begin(), cells.end(), [&](const CellResult* a, const CellResult* b) {
      return order[a->row] < order[b->row];
    });
    html += "<h3>" + Escape(scene) + "</h3>\n<div class=\"row\">\n<div class=\"cell\">" +
            Img(cells.front()->left_png, scene + " left") + "left image</div>\n";
    for (const CellResult* c : cells) {
      char figures[96];
      std::snprintf(figures, sizeof(figures), "EPE %.2f, bad-2 %.1f %%", c->epe, c->bad2);
      html += "<div class=\"cell\">" + Img(c->disparity_png, c->row + " disparity") +
              Img(c->error_png, c->row + " error") + Escape(c->row) + "<br>" + figures + "</div>\n";
    }
    html += "</div>\n";
    for (const CellResult* c : cells) {
      if (c->sampling_png.empty()) continue;
      html += "<div class=\"cell sampling\">" + Img(c->sampling_png, c->row + " neighbours") + Escape(c->row) +
              ": learned neighbours of four pixels, per quadrant the one they reach farthest from (lines in the "
              "image; insets magnified, disc area = weight), as the paper's Figure 5</div>\n";
    }
  }
  html +=
      "<script>\nwindow.addEventListener('load', function () {\n"
      "  var imgs = document.images, ok = 0, bad = 0;\n"
      "  for (var i = 0; i < imgs.length; ++i) {\n"
      "    if (imgs[i].complete && imgs[i].naturalWidth > 0) ++ok; else ++bad;\n"
      "  }\n"
      "  document.getElementById('check').textContent = 'images: ' + ok + ' decoded, ' + bad + ' failed';\n"
      "});\n</script>\n</body></html>\n";
  struct stat info {};
  if (stat(dir.c_str(), &info) != 0 && mkdir(dir.c_str(), 0777) != 0) {
    throw IoError("report: cannot create the folder '" + dir + "'");
  }
  io::WriteFileAtomic(dir + "/index.html", html);
}

}  // namespace stereo::ablate
