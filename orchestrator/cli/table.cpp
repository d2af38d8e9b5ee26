#include "orchestrator/cli/table.h"

#include <algorithm>
#include <iostream>

#include <fmt/format.h>

namespace triax::cli {
namespace {

std::string csv_field(const std::string& value) {
  if (value.find_first_of(",\"\n") == std::string::npos) return value;
  std::string quoted = "\"";
  for (char c : value) quoted += c == '"' ? std::string("\"\"") : std::string(1, c);
  return quoted + "\"";
}

/// Display width in characters (UTF-8 aware: continuation bytes do not count).
std::size_t width(const std::string& text) {
  return static_cast<std::size_t>(std::count_if(text.begin(), text.end(), [](char c) { return (c & 0xC0) != 0x80; }));
}

}  // namespace

void write_csv(const QueryResult& result, std::ostream& out) {
  for (std::size_t c = 0; c < result.columns.size(); ++c) out << (c ? "," : "") << csv_field(result.columns[c]);
  out << "\n";
  for (const auto& row : result.rows) {
    for (std::size_t c = 0; c < row.size(); ++c) out << (c ? "," : "") << csv_field(row[c]);
    out << "\n";
  }
}

void print_table(const QueryResult& result, bool csv) {
  if (csv) {
    write_csv(result, std::cout);
    return;
  }
  std::vector<std::size_t> widths(result.columns.size(), 0);
  for (std::size_t c = 0; c < result.columns.size(); ++c) widths[c] = width(result.columns[c]);
  for (const auto& row : result.rows)
    for (std::size_t c = 0; c < row.size() && c < widths.size(); ++c)
      widths[c] = std::max(widths[c], std::min<std::size_t>(width(row[c]), 60));
  const auto line = [&](const std::vector<std::string>& cells) {
    std::string out;
    for (std::size_t c = 0; c < cells.size(); ++c) {
      std::string cell = cells[c];
      if (width(cell) > 60) cell = cell.substr(0, 57) + "...";
      out += cell + std::string(widths[c] > width(cell) ? widths[c] - width(cell) : 0, ' ') +
             (c + 1 < cells.size() ? "  " : "");
    }
    fmt::print("{}\n", out);
  };
  line(result.columns);
  std::vector<std::string> rule;
  for (std::size_t w : widths) rule.push_back(std::string(w, '-'));
  line(rule);
  for (const auto& row : result.rows) line(row);
  fmt::print("({} row{})\n", result.rows.size(), result.rows.size() == 1 ? "" : "s");
}

}  // namespace triax::cli
