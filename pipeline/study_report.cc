// The study's outputs: results.csv, the paper's Table 1 and Table 2, and a self-contained HTML
// report with inline SVG charts.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <set>

#include "reefmesh/version.h"
#include "study_command.h"
#include "util/html.h"

namespace reefmesh {
namespace {

std::string Fixed(double v, int digits) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*f", digits, v);
  return buf;
}

std::string CsvCell(const std::string& s) {
  if (s.find_first_of(",\"\n") == std::string::npos) return s;
  std::string q = "\"";
  for (char c : s) q += c == '"' ? std::string("\"\"") : std::string(1, c == '\n' ? ' ' : c);
  return q + "\"";
}

double Share(int part, int whole) { return whole > 0 ? 100.0 * part / whole : 0.0; }

// Pairs, enhancements and features in the order they first appear.
struct Layout {
  std::vector<std::string> pairs, enhancements, features;
  // (pair, enhancement, features, stage) -> row
  std::map<std::tuple<std::string, std::string, std::string, std::string>, const StudyRow*> at;
  std::set<std::string> failed_pairs;
  std::map<std::string, std::string> failure;  // pair -> reason (first failed row)

  explicit Layout(const std::vector<StudyRow>& rows) {
    auto add = [](std::vector<std::string>& v, const std::string& s) {
      if (std::find(v.begin(), v.end(), s) == v.end()) v.push_back(s);
    };
    for (const StudyRow& r : rows) {
      add(pairs, r.pair);
      add(enhancements, r.enhancement);
      add(features, r.features);
      at[{r.pair, r.enhancement, r.features, r.stage}] = &r;
      if (r.failed && !failure.count(r.pair)) failure[r.pair] = r.reason;
    }
  }
  const StudyRow* Get(const std::string& p, const std::string& e, const std::string& f,
                      const std::string& s) const {
    const auto it = at.find({p, e, f, s});
    return it == at.end() ? nullptr : it->second;
  }
  bool HasStage(const std::string& stage) const {
    return std::any_of(at.begin(), at.end(),
                       [&](const auto& kv) { return std::get<3>(kv.first) == stage; });
  }
};

// Percent gain of `value` over `base`, or nothing when the base is 0.
std::optional<double> Gain(int value, int base) {
  if (base <= 0) return std::nullopt;
  return 100.0 * (value - base) / base;
}

std::string SignedPct(double v) { return (v >= 0 ? "+" : "") + Fixed(v, 1) + "%"; }

// Markdown table body rows for table 2 of one feature type; returns "" when "none" is missing.
struct Table2 {
  std::vector<std::string> enhancements;                  // without none
  std::vector<std::vector<std::optional<double>>> gains;  // per pair, 2 per enhancement
  std::vector<std::optional<double>> average;
};

Table2 ComputeTable2(const Layout& l, const std::string& f) {
  Table2 t;
  for (const std::string& e : l.enhancements) {
    if (e != "none") t.enhancements.push_back(e);
  }
  const size_t cols = 2 * t.enhancements.size();
  std::vector<double> sum(cols, 0);
  std::vector<int> n(cols, 0);
  for (const std::string& p : l.pairs) {
    std::vector<std::optional<double>> row(cols);
    for (size_t k = 0; k < t.enhancements.size(); ++k) {
      for (int s = 0; s < 2; ++s) {
        const char* stage = s == 0 ? "matched" : "outlier_rule";
        const StudyRow* base = l.Get(p, "none", f, stage);
        const StudyRow* r = l.Get(p, t.enhancements[k], f, stage);
        if (base == nullptr || r == nullptr || base->failed || r->failed) continue;
        row[2 * k + s] = Gain(r->matches, base->matches);
        if (row[2 * k + s]) {
          sum[2 * k + s] += *row[2 * k + s];
          ++n[2 * k + s];
        }
      }
    }
    t.gains.push_back(row);
  }
  for (size_t c = 0; c < cols; ++c) {
    t.average.push_back(n[c] > 0 ? std::optional<double>(sum[c] / n[c]) : std::nullopt);
  }
  return t;
}

}  // namespace

std::string StudyResultsCsv(const std::vector<StudyRow>& rows) {
  std::string csv =
      "pair,enhancement,features,stage,status,keypoints_left,keypoints_right,matches,points,"
      "compared,"
      "median_depth_error_pct,median_signed_depth_error_pct,within_1pct,within_5pct,wrong_pct,"
      "reason\n";
  for (const StudyRow& r : rows) {
    csv += CsvCell(r.pair) + "," + r.enhancement + "," + r.features + "," + r.stage + ",";
    if (r.failed) {
      csv += "failed,,,,,,,,,,," + CsvCell(r.reason) + "\n";
      continue;
    }
    const DepthAccuracy& a = r.accuracy;
    csv += "ok," + std::to_string(r.keypoints_left) + "," + std::to_string(r.keypoints_right) +
           "," + std::to_string(r.matches) + ",";
    if (r.has_truth) {
      csv += std::to_string(a.points) + "," + std::to_string(a.compared) + ",";
      if (a.compared > 0) {
        csv += Fixed(a.median_error_pct, 4) + "," + Fixed(a.median_signed_error_pct, 4) + "," +
               Fixed(Share(a.within_1pct, a.compared), 2) + "," +
               Fixed(Share(a.within_5pct, a.compared), 2) + "," +
               Fixed(Share(a.wrong(), a.compared), 2);
      } else {
        csv += ",,,,";
      }
    } else {
      csv += ",,,,,,";
    }
    csv += ",\n";
  }
  return csv;
}

std::string StudyTable1Markdown(const std::vector<StudyRow>& rows) {
  const Layout l(rows);
  std::string md =
      "# Table 1: matches before and after the paper's outlier removal\n\n"
      "Laid out like Andono et al.'s Table 1: per pair, for no enhancement and each enhancement, "
      "the "
      "matches after matching (\"before\") and after the paper's mean-distance rule (\"after\").\n";
  if (!l.HasStage("matched") || !l.HasStage("outlier_rule")) {
    return md + "\nNot available: the study ran without the matched and outlier_rule stages.\n";
  }
  for (const std::string& f : l.features) {
    md += "\n## " + f + "\n\n| pair |";
    std::string sep = "|---|";
    for (const std::string& e : l.enhancements) {
      md += " " + e + " before | " + e + " after |";
      sep += "---:|---:|";
    }
    md += "\n" + sep + "\n";
    for (const std::string& p : l.pairs) {
      md += "| " + p + " |";
      for (const std::string& e : l.enhancements) {
        for (const char* stage : {"matched", "outlier_rule"}) {
          const StudyRow* r = l.Get(p, e, f, stage);
          md += " " +
                (r == nullptr ? std::string("-")
                 : r->failed  ? std::string("failed")
                              : std::to_string(r->matches)) +
                " |";
        }
      }
      md += "\n";
    }
  }
  if (!l.failure.empty()) {
    md += "\nFailed pairs:\n\n";
    for (const auto& [p, reason] : l.failure) md += "- " + p + ": " + reason + "\n";
  }
  return md;
}

std::string StudyTable2Markdown(const std::vector<StudyRow>& rows) {
  const Layout l(rows);
  std::string md =
      "# Table 2: gain in matches over no enhancement\n\n"
      "Laid out like Andono et al.'s Table 2: per pair and enhancement, 100 * (matches - matches "
      "without enhancement) / matches without enhancement, before and after the paper's outlier "
      "removal. The average row is the mean of the pairs' gains (pairs without a match when "
      "unenhanced, or failed, are left out).\n";
  if (!l.HasStage("matched") || !l.HasStage("outlier_rule") ||
      std::find(l.enhancements.begin(), l.enhancements.end(), "none") == l.enhancements.end()) {
    return md +
           "\nNot available: needs the enhancement none and the matched and outlier_rule stages.\n";
  }
  for (const std::string& f : l.features) {
    const Table2 t = ComputeTable2(l, f);
    md += "\n## " + f + "\n\n| pair |";
    std::string sep = "|---|";
    for (const std::string& e : t.enhancements) {
      md += " " + e + " before | " + e + " after |";
      sep += "---:|---:|";
    }
    md += "\n" + sep + "\n";
    auto line = [&](const std::string& name, const std::vector<std::optional<double>>& v) {
      md += "| " + name + " |";
      for (const auto& g : v) md += " " + (g ? SignedPct(*g) : std::string("-")) + " |";
      md += "\n";
    };
    for (size_t i = 0; i < l.pairs.size(); ++i) line(l.pairs[i], t.gains[i]);
    line("**average**", t.average);
  }
  return md;
}

namespace {

struct Series {
  std::string name;
  std::vector<double> values;  // one per group; NaN = none
};

const char* const kColors[] = {"#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b"};

// Grouped bar chart as inline SVG.
std::string BarChart(const std::string& title, const std::string& y_label,
                     const std::vector<std::string>& groups, const std::vector<Series>& series) {
  const int width = 760, height = 300, left = 60, bottom = 60, top = 30, right = 130;
  const double plot_w = width - left - right, plot_h = height - top - bottom;
  double max_v = 0;
  for (const Series& s : series) {
    for (double v : s.values) {
      if (std::isfinite(v)) max_v = std::max(max_v, v);
    }
  }
  if (max_v <= 0) max_v = 1;
  // A round axis maximum: 1, 2 or 5 times a power of ten.
  const double mag = std::pow(10.0, std::floor(std::log10(max_v)));
  double axis_max = mag;
  for (double m : {1.0, 2.0, 5.0, 10.0}) {
    if (m * mag >= max_v) {
      axis_max = m * mag;
      break;
    }
  }
  std::string svg = "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" + std::to_string(width) +
                    "\" height=\"" + std::to_string(height) +
                    "\" font-family=\"sans-serif\" font-size=\"11\">\n";
  svg += "<text x=\"" + std::to_string(width / 2) +
         "\" y=\"16\" text-anchor=\"middle\" font-size=\"13\">" + HtmlEscape(title) + "</text>\n";
  for (int k = 0; k <= 5; ++k) {
    const double v = axis_max * k / 5, y = top + plot_h - plot_h * k / 5;
    svg += "<line x1=\"" + Fixed(left, 0) + "\" x2=\"" + Fixed(left + plot_w, 0) + "\" y1=\"" +
           Fixed(y, 1) + "\" y2=\"" + Fixed(y, 1) + "\" stroke=\"#ddd\"/>";
    svg += "<text x=\"" + Fixed(left - 4, 0) + "\" y=\"" + Fixed(y + 4, 1) +
           "\" text-anchor=\"end\">" + (axis_max >= 10 ? Fixed(v, 0) : Fixed(v, 2)) + "</text>\n";
  }
  svg += "<text transform=\"translate(14," + Fixed(top + plot_h / 2, 0) +
         ") rotate(-90)\" text-anchor=\"middle\">" + HtmlEscape(y_label) + "</text>\n";
  const double group_w = plot_w / std::max<size_t>(1, groups.size());
  const double bar_w = 0.8 * group_w / std::max<size_t>(1, series.size());
  for (size_t g = 0; g < groups.size(); ++g) {
    const double gx = left + g * group_w;
    svg += "<text x=\"" + Fixed(gx + group_w / 2, 1) + "\" y=\"" + Fixed(top + plot_h + 16, 0) +
           "\" text-anchor=\"middle\">" + HtmlEscape(groups[g]) + "</text>\n";
    for (size_t s = 0; s < series.size(); ++s) {
      const double v = series[s].values[g];
      if (!std::isfinite(v)) continue;
      const double h = plot_h * v / axis_max;
      const double x = gx + 0.1 * group_w + s * bar_w;
      svg += "<rect x=\"" + Fixed(x, 1) + "\" y=\"" + Fixed(top + plot_h - h, 1) + "\" width=\"" +
             Fixed(bar_w * 0.92, 1) + "\" height=\"" + Fixed(h, 1) + "\" fill=\"" + kColors[s % 6] +
             "\"><title>" + HtmlEscape(series[s].name + ", " + groups[g] + ": " + Fixed(v, 2)) +
             "</title></rect>\n";
    }
  }
  svg += "<line x1=\"" + Fixed(left, 0) + "\" x2=\"" + Fixed(left + plot_w, 0) + "\" y1=\"" +
         Fixed(top + plot_h, 0) + "\" y2=\"" + Fixed(top + plot_h, 0) + "\" stroke=\"#333\"/>\n";
  for (size_t s = 0; s < series.size(); ++s) {
    const double y = top + 10 + 18.0 * s;
    svg += "<rect x=\"" + Fixed(width - right + 12, 0) + "\" y=\"" + Fixed(y - 9, 0) +
           "\" width=\"12\" height=\"12\" fill=\"" + kColors[s % 6] + "\"/><text x=\"" +
           Fixed(width - right + 30, 0) + "\" y=\"" + Fixed(y + 1, 0) + "\">" +
           HtmlEscape(series[s].name) + "</text>\n";
  }
  return svg + "</svg>\n";
}

// Markdown table (the subset table1/table2 use) as HTML.
std::string MarkdownToHtml(const std::string& md) {
  std::string html;
  bool in_table = false;
  size_t pos = 0;
  while (pos < md.size()) {
    size_t end = md.find('\n', pos);
    if (end == std::string::npos) end = md.size();
    const std::string line = md.substr(pos, end - pos);
    pos = end + 1;
    if (line.rfind("|", 0) == 0) {
      if (line.rfind("|---", 0) == 0) continue;
      std::vector<std::string> cells;
      size_t a = 1;
      while (a < line.size()) {
        const size_t b = line.find('|', a);
        if (b == std::string::npos) break;
        std::string c = line.substr(a, b - a);
        c.erase(0, c.find_first_not_of(' '));
        c.erase(c.find_last_not_of(' ') + 1);
        cells.push_back(c);
        a = b + 1;
      }
      const char* tag = in_table ? "td" : "th";
      html += in_table ? "<tr>" : "<table><tr>";
      for (const std::string& c : cells)
        html += std::string("<") + tag + ">" + HtmlEscape(c) + "</" + tag + ">";
      html += "</tr>\n";
      in_table = true;
      continue;
    }
    if (in_table) html += "</table>\n";
    in_table = false;
    if (line.rfind("## ", 0) == 0)
      html += "<h3>" + HtmlEscape(line.substr(3)) + "</h3>\n";
    else if (line.rfind("# ", 0) == 0)
      html += "<h2>" + HtmlEscape(line.substr(2)) + "</h2>\n";
    else if (!line.empty())
      html += "<p>" + HtmlEscape(line) + "</p>\n";
  }
  if (in_table) html += "</table>\n";
  return html;
}

}  // namespace

std::string StudyReportHtml(const std::vector<StudyRow>& rows, const std::string& title) {
  const Layout l(rows);
  std::string html =
      "<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>" + HtmlEscape(title) +
      "</title>\n<style>body{font-family:sans-serif;max-width:1100px;margin:20px auto;color:#222}"
      "table{border-collapse:collapse;margin:8px 0 16px;font-size:12px}"
      "td,th{border:1px solid #ccc;padding:3px 6px;text-align:right}"
      "td:first-child,th:first-child{text-align:left}th{background:#f0f0f0}"
      "svg{display:block;margin:8px 0 18px}</style></head><body>\n";
  html += "<h1>" + HtmlEscape(title) + "</h1>\n<p>reefmesh " + std::string(kVersion) + "; " +
          std::to_string(l.pairs.size()) + " pairs, " + std::to_string(l.failure.size()) +
          " failed.</p>\n";

  // Charts: totals over pairs per enhancement (groups) and features (series).
  html += "<h2>Charts</h2>\n";
  const std::vector<std::pair<std::string, std::string>> count_stages = {
      {"matched", "matches (before outlier removal)"},
      {"outlier_rule", "matches after the paper's rule"},
      {"filters", "matches after the geometric filters"}};
  for (const auto& [stage, label] : count_stages) {
    if (!l.HasStage(stage)) continue;
    std::vector<Series> series;
    for (const std::string& f : l.features) {
      Series s{f, {}};
      for (const std::string& e : l.enhancements) {
        double sum = 0;
        for (const std::string& p : l.pairs) {
          const StudyRow* r = l.Get(p, e, f, stage);
          if (r != nullptr && !r->failed) sum += r->matches;
        }
        s.values.push_back(sum);
      }
      series.push_back(s);
    }
    html += BarChart("Counts: " + label + ", summed over pairs", "matches", l.enhancements, series);
  }
  bool any_truth = std::any_of(rows.begin(), rows.end(), [](const StudyRow& r) {
    return r.has_truth && r.accuracy.compared > 0;
  });
  if (any_truth) {
    for (const auto& [stage, label] : count_stages) {
      if (!l.HasStage(stage)) continue;
      std::vector<Series> wrong, median;
      for (const std::string& f : l.features) {
        Series w{f, {}}, m{f, {}};
        for (const std::string& e : l.enhancements) {
          int compared = 0, bad = 0, n = 0;
          double med = 0;
          for (const std::string& p : l.pairs) {
            const StudyRow* r = l.Get(p, e, f, stage);
            if (r == nullptr || r->failed || !r->has_truth || r->accuracy.compared == 0) continue;
            compared += r->accuracy.compared;
            bad += r->accuracy.wrong();
            med += r->accuracy.median_error_pct;
            ++n;
          }
          w.values.push_back(compared > 0 ? Share(bad, compared) : NAN);
          m.values.push_back(n > 0 ? med / n : NAN);
        }
        wrong.push_back(w);
        median.push_back(m);
      }
      html += BarChart("Accuracy: wrong (> 5% depth error) share, " + label +
                           ", pooled over pairs with ground truth",
                       "% of compared points", l.enhancements, wrong);
      if (stage == "filters") {
        html += BarChart(
            "Accuracy: median depth error after the geometric filters, mean over pairs with ground "
            "truth",
            "median error, %", l.enhancements, median);
      }
    }
  } else {
    html += "<p>No pair has ground truth: counts only.</p>\n";
  }

  // Accuracy table at each stage.
  if (any_truth) {
    html +=
        "<h2>Accuracy per "
        "pair</h2>\n<table><tr><th>pair</th><th>enhancement</th><th>features</th><th>stage</th>"
        "<th>matches</th><th>compared</th><th>median error %</th><th>within 1%</th><th>within "
        "5%</th><th>wrong %</th></tr>\n";
    for (const StudyRow& r : rows) {
      if (r.failed || !r.has_truth || r.accuracy.compared == 0) continue;
      const DepthAccuracy& a = r.accuracy;
      html += "<tr><td>" + HtmlEscape(r.pair) + "</td><td>" + r.enhancement + "</td><td>" +
              r.features + "</td><td>" + r.stage + "</td><td>" + std::to_string(r.matches) +
              "</td><td>" + std::to_string(a.compared) + "</td><td>" +
              Fixed(a.median_error_pct, 2) + "</td><td>" +
              Fixed(Share(a.within_1pct, a.compared), 1) + "</td><td>" +
              Fixed(Share(a.within_5pct, a.compared), 1) + "</td><td>" +
              Fixed(Share(a.wrong(), a.compared), 1) + "</td></tr>\n";
    }
    html += "</table>\n";
  }
  html += MarkdownToHtml(StudyTable1Markdown(rows));
  html += MarkdownToHtml(StudyTable2Markdown(rows));
  return html + "</body></html>\n";
}

}  // namespace reefmesh
