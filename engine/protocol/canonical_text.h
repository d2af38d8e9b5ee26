#pragma once
// Reading a case's canonical text (case_key_text, preparation_key_text): one `key=value` line per
// field, the PSD as repeated `psd=diameter:count` lines.
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace triax {

/// The (key, value) pairs of `text`'s `key=value` lines, in order; lines without '=' are skipped.
inline std::vector<std::pair<std::string, std::string>> canonical_entries(std::string_view text) {
  std::vector<std::pair<std::string, std::string>> entries;
  std::size_t from = 0;
  while (from < text.size()) {
    std::size_t to = text.find('\n', from);
    if (to == std::string_view::npos) to = text.size();
    const std::string_view line = text.substr(from, to - from);
    from = to + 1;
    const std::size_t eq = line.find('=');
    if (eq == std::string_view::npos) continue;
    entries.emplace_back(std::string(line.substr(0, eq)), std::string(line.substr(eq + 1)));
  }
  return entries;
}

}  // namespace triax
