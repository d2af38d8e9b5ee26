#pragma once
// Text about TOML values for error messages, shared by the case and study file readers.
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <toml++/toml.h>

namespace triax::toml_text {

/// "a string", "an integer", ...: what a node is, for "expected X, got Y".
const char* type_name(const toml::node& node);
/// The value as written on one line; numbers in their shortest exact form.
std::string value_text(const toml::node& node);
/// Longest value a message shows, bytes (about a line).
inline constexpr std::size_t kShownValueBytes = 100;
/// value_text for a message: at most about kShownValueBytes, a longer array or string cut with
/// "…" and its length, so that an error about a 10⁵-value axis stays one line.
std::string shown_text(const toml::node& node);
/// Optimal-string-alignment edit distance.
std::size_t edit_distance(std::string_view a, std::string_view b);
/// The candidate closest to `word` when it is a plausible typo of it.
std::optional<std::string> closest(std::string_view word, const std::vector<std::string>& candidates);

}  // namespace triax::toml_text
