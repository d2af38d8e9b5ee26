#include "orchestrator/study/toml_text.h"

#include <algorithm>
#include <sstream>

#include <fmt/format.h>
#include <fmt/ranges.h>

namespace triax::toml_text {

const char* type_name(const toml::node& node) {
  switch (node.type()) {
    case toml::node_type::string:
      return "a string";
    case toml::node_type::integer:
      return "an integer";
    case toml::node_type::floating_point:
      return "a float";
    case toml::node_type::boolean:
      return "a boolean";
    case toml::node_type::date:
      return "a date";
    case toml::node_type::time:
      return "a time";
    case toml::node_type::date_time:
      return "a date-time";
    case toml::node_type::array:
      return "an array";
    case toml::node_type::table:
      return "a table";
    default:
      return "nothing";
  }
}

/// The value on one line; numbers in their shortest exact form.
std::string value_text(const toml::node& node) {
  if (const auto* text = node.as_string()) return fmt::format("\"{}\"", text->get());
  if (const auto* integral = node.as_integer()) return fmt::format("{}", integral->get());
  if (const auto* floating = node.as_floating_point()) return fmt::format("{}", floating->get());
  if (const auto* boolean = node.as_boolean()) return boolean->get() ? "true" : "false";
  if (node.is_table()) return "{...}";
  if (const auto* items = node.as_array()) {
    std::vector<std::string> elements;
    for (const toml::node& item : *items) elements.push_back(value_text(item));
    return fmt::format("[{}]", fmt::join(elements, ", "));
  }
  std::ostringstream out;  // dates and times
  node.visit([&](const auto& value) { out << value; });
  return out.str();
}

std::string shown_text(const toml::node& node) {
  if (const auto* text = node.as_string(); text && text->get().size() > kShownValueBytes) {
    std::size_t cut = kShownValueBytes;
    while (cut > 0 && (static_cast<unsigned char>(text->get()[cut]) & 0xC0) == 0x80) --cut;  // whole UTF-8 characters
    return fmt::format("\"{}…\" ({} bytes)", text->get().substr(0, cut), text->get().size());
  }
  if (const auto* items = node.as_array()) {
    std::string shown;
    std::size_t count = 0;
    for (const toml::node& item : *items) {
      const std::string element = shown_text(item);
      if (count > 0 && shown.size() + element.size() > kShownValueBytes)
        return fmt::format("[{}, … ({} values)]", shown, items->size());
      shown += (count++ > 0 ? ", " : "") + element;
    }
    return fmt::format("[{}]", shown);
  }
  return value_text(node);
}

/// Optimal-string-alignment edit distance (a swap of neighbours counts as one edit).
std::size_t edit_distance(std::string_view a, std::string_view b) {
  std::vector<std::vector<std::size_t>> d(a.size() + 1, std::vector<std::size_t>(b.size() + 1));
  for (std::size_t i = 0; i <= a.size(); ++i) d[i][0] = i;
  for (std::size_t j = 0; j <= b.size(); ++j) d[0][j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i)
    for (std::size_t j = 1; j <= b.size(); ++j) {
      const std::size_t substitution = a[i - 1] == b[j - 1] ? 0 : 1;
      d[i][j] = std::min({d[i - 1][j] + 1, d[i][j - 1] + 1, d[i - 1][j - 1] + substitution});
      if (i > 1 && j > 1 && a[i - 1] == b[j - 2] && a[i - 2] == b[j - 1])
        d[i][j] = std::min(d[i][j], d[i - 2][j - 2] + 1);
    }
  return d[a.size()][b.size()];
}

/// The candidate closest to `word`, if close enough to be a plausible typo.
std::optional<std::string> closest(std::string_view word, const std::vector<std::string>& candidates) {
  std::optional<std::string> best;
  std::size_t best_distance = std::max<std::size_t>(2, word.size() / 3) + 1;
  for (const std::string& candidate : candidates) {
    const std::size_t distance = edit_distance(word, candidate);
    if (distance < best_distance) {
      best_distance = distance;
      best = candidate;
    }
  }
  return best;
}

}  // namespace triax::toml_text
