#pragma once
// The one way Triax writes JSON (the database's *_json columns, `triax inspect --json`): RFC 8259
// strings, every value through fmt. Reading stays with SQLite's json_extract and the readers of
// each column.
#include <concepts>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

namespace triax::json {

/// `text` as a JSON string, quotes included: `"` and `\` escaped, control characters (U+0000 to
/// U+001F) as \b \f \n \r \t or \u00XX; every other byte passes through, so UTF-8 stays UTF-8.
std::string quoted(std::string_view text);

/// A JSON number: the shortest text that reads back as the same double; null for a NaN or an
/// infinity, which JSON has not.
std::string number(double value);

/// Builds one JSON value, commas and nesting kept by the writer:
///   Writer w; w.begin_object().field("n", 3).key("xs").begin_array().value(1.5).end_array().end_object();
///   w.text() == R"({"n": 3, "xs": [1.5]})"
/// Misuse (a value where a key is due, unbalanced ends, text() before the end) throws std::logic_error.
class Writer {
 public:
  Writer& begin_object();
  Writer& end_object();
  Writer& begin_array();
  Writer& end_array();
  /// The next member's name, inside an object.
  Writer& key(std::string_view name);

  Writer& value(std::string_view text);
  Writer& value(const char* text) { return value(std::string_view(text)); }
  Writer& value(const std::string& text) { return value(std::string_view(text)); }
  Writer& value(double x);
  Writer& value(bool b);
  template <std::integral Integer>
  requires(!std::same_as<Integer, bool>) Writer& value(Integer n) { return raw(std::to_string(n)); }
  Writer& null();
  /// An array of numbers.
  Writer& value(const std::vector<double>& xs);

  /// key(name) then value(v).
  template <class Value>
  Writer& field(std::string_view name, const Value& v) {
    key(name);
    return value(v);
  }

  /// The finished JSON text: exactly one complete value.
  [[nodiscard]] const std::string& text() const;

 private:
  enum class Scope : std::uint8_t { object, array };
  Writer& raw(std::string_view json);  // a complete value at the current place
  void before_value();
  void open(Scope scope, char bracket);
  void close(Scope scope, char bracket);

  std::string out_;
  std::vector<Scope> scopes_;
  std::vector<bool> empty_;  // per open scope: nothing written in it yet
  bool key_pending_ = false;
  bool complete_ = false;
};

}  // namespace triax::json
