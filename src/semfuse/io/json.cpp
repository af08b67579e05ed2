#include "semfuse/io/json.hpp"

#include <fmt/format.h>

#include <cmath>

#include "semfuse/core/error.hpp"

namespace semfuse::io {

std::string json_quote(std::string_view s) {
  std::string out;
  out.reserve(s.size() + 2);
  out.push_back('"');
  for (const char ch : s) {
    const auto c = static_cast<unsigned char>(ch);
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
        if (c < 0x20) {
          out += fmt::format("\\u{:04x}", static_cast<unsigned>(c));
        } else {
          out.push_back(ch);  // UTF-8 bytes pass through unchanged
        }
    }
  }
  out.push_back('"');
  return out;
}

void JsonWriter::newline() {
  if (indent_ <= 0) return;
  out_.push_back('\n');
  out_.append(stack_.size() * static_cast<std::size_t>(indent_), ' ');
}

void JsonWriter::before_value() {
  if (stack_.empty()) {
    ensure(!wrote_root_, "JsonWriter: a document has exactly one root value");
    wrote_root_ = true;
    return;
  }
  Level& top = stack_.back();
  if (top.scope == Scope::kObject) {
    ensure(top.key_pending, "JsonWriter: a value inside an object needs a key first");
    top.key_pending = false;
    return;
  }
  if (!top.first) out_ += indent_ > 0 ? "," : ", ";
  top.first = false;
  newline();
}

void JsonWriter::raw(std::string_view token) {
  before_value();
  out_.append(token);
}

JsonWriter& JsonWriter::begin_object() {
  before_value();
  out_.push_back('{');
  stack_.push_back({Scope::kObject});
  return *this;
}

JsonWriter& JsonWriter::end_object() {
  ensure(!stack_.empty() && stack_.back().scope == Scope::kObject && !stack_.back().key_pending,
         "JsonWriter: end_object() without a matching begin_object() (or after a dangling key)");
  const bool empty = stack_.back().first;
  stack_.pop_back();
  if (!empty) newline();
  out_.push_back('}');
  return *this;
}

JsonWriter& JsonWriter::begin_array() {
  before_value();
  out_.push_back('[');
  stack_.push_back({Scope::kArray});
  return *this;
}

JsonWriter& JsonWriter::end_array() {
  ensure(!stack_.empty() && stack_.back().scope == Scope::kArray,
         "JsonWriter: end_array() without a matching begin_array()");
  const bool empty = stack_.back().first;
  stack_.pop_back();
  if (!empty) newline();
  out_.push_back(']');
  return *this;
}

JsonWriter& JsonWriter::key(std::string_view name) {
  ensure(!stack_.empty() && stack_.back().scope == Scope::kObject && !stack_.back().key_pending,
         "JsonWriter: key('{}') outside an object or twice in a row", name);
  Level& top = stack_.back();
  if (!top.first) out_ += indent_ > 0 ? "," : ", ";
  top.first = false;
  newline();
  out_ += json_quote(name);
  out_ += ": ";
  top.key_pending = true;
  return *this;
}

JsonWriter& JsonWriter::value(std::string_view s) {
  raw(json_quote(s));
  return *this;
}

JsonWriter& JsonWriter::value(double v) {
  if (!std::isfinite(v)) return null();
  raw(fmt::format("{}", v));  // shortest representation that round-trips
  return *this;
}

JsonWriter& JsonWriter::value_fixed(double v, int decimals) {
  if (!std::isfinite(v)) return null();
  std::string s = fmt::format("{:.{}f}", v, decimals < 0 ? 0 : decimals);
  if (s.find('.') != std::string::npos) {
    while (s.back() == '0') s.pop_back();
    if (s.back() == '.') s.pop_back();
  }
  raw(s == "-0" ? std::string_view("0") : std::string_view(s));
  return *this;
}

JsonWriter& JsonWriter::value(std::int64_t v) {
  raw(fmt::format("{}", v));
  return *this;
}

JsonWriter& JsonWriter::value(std::uint64_t v) {
  raw(fmt::format("{}", v));
  return *this;
}

JsonWriter& JsonWriter::value(bool v) {
  raw(v ? "true" : "false");
  return *this;
}

JsonWriter& JsonWriter::null() {
  raw("null");
  return *this;
}

}  // namespace semfuse::io
