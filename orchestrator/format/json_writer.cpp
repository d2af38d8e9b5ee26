#include "orchestrator/format/json_writer.h"

#include <cmath>
#include <stdexcept>

#include <fmt/format.h>

namespace triax::json {

std::string quoted(std::string_view text) {
  std::string out;
  out.reserve(text.size() + 2);
  out += '"';
  for (const char c : text) {
    switch (c) {
      case '"':
        out += "\\\"";
        break;
      case '\\':
        out += "\\\\";
        break;
      case '\b':
        out += "\\b";
        break;
      case '\f':
        out += "\\f";
        break;
      case '\n':
        out += "\\n";
        break;
      case '\r':
        out += "\\r";
        break;
      case '\t':
        out += "\\t";
        break;
      default:
        if (static_cast<unsigned char>(c) < 0x20)
          out += fmt::format("\\u{:04x}", static_cast<unsigned>(c));
        else
          out += c;
    }
  }
  out += '"';
  return out;
}

std::string number(double value) { return std::isfinite(value) ? fmt::format("{}", value) : "null"; }

void Writer::before_value() {
  if (complete_) throw std::logic_error("JSON writer: a second value after the complete one");
  if (scopes_.empty()) return;
  if (scopes_.back() == Scope::object) {
    if (!key_pending_) throw std::logic_error("JSON writer: a value in an object needs its key first");
    key_pending_ = false;
    return;
  }
  if (!empty_.back()) out_ += ", ";
  empty_.back() = false;
}

Writer& Writer::raw(std::string_view json) {
  before_value();
  out_ += json;
  if (scopes_.empty()) complete_ = true;
  return *this;
}

void Writer::open(Scope scope, char bracket) {
  before_value();
  out_ += bracket;
  scopes_.push_back(scope);
  empty_.push_back(true);
}

void Writer::close(Scope scope, char bracket) {
  if (scopes_.empty() || scopes_.back() != scope || key_pending_)
    throw std::logic_error(fmt::format("JSON writer: '{}' does not close what is open", bracket));
  out_ += bracket;
  scopes_.pop_back();
  empty_.pop_back();
  if (scopes_.empty()) complete_ = true;
}

Writer& Writer::begin_object() {
  open(Scope::object, '{');
  return *this;
}
Writer& Writer::end_object() {
  close(Scope::object, '}');
  return *this;
}
Writer& Writer::begin_array() {
  open(Scope::array, '[');
  return *this;
}
Writer& Writer::end_array() {
  close(Scope::array, ']');
  return *this;
}

Writer& Writer::key(std::string_view name) {
  if (scopes_.empty() || scopes_.back() != Scope::object || key_pending_)
    throw std::logic_error(fmt::format("JSON writer: key \"{}\" outside an object or after another key", name));
  if (!empty_.back()) out_ += ", ";
  empty_.back() = false;
  out_ += quoted(name);
  out_ += ": ";
  key_pending_ = true;
  return *this;
}

Writer& Writer::value(std::string_view text) { return raw(quoted(text)); }
Writer& Writer::value(double x) { return raw(number(x)); }
Writer& Writer::value(bool b) { return raw(b ? "true" : "false"); }
Writer& Writer::null() { return raw("null"); }

Writer& Writer::value(const std::vector<double>& xs) {
  begin_array();
  for (const double x : xs) value(x);
  return end_array();
}

const std::string& Writer::text() const {
  if (!complete_) throw std::logic_error("JSON writer: the value is not complete");
  return out_;
}

}  // namespace triax::json
