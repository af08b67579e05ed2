#pragma once
/// A small streaming JSON writer (no DOM): objects, arrays, keys and scalar values, written in
/// order into a string. Strings are escaped per RFC 8259; non-finite numbers are written as null
/// (JSON has no NaN / Inf).

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

namespace semfuse::io {

/// Builds one JSON document. Misuse (a value in an object without a key, unbalanced end_*) throws
/// semfuse::Error. Usage:
///   JsonWriter w; w.begin_object(); w.key("a").value(1); w.key("b").begin_array();
///   w.value("x"); w.end_array(); w.end_object(); write_file_atomic(path, w.str());
class JsonWriter {
 public:
  /// `indent` > 0 pretty-prints with that many spaces per level; 0 writes one line.
  explicit JsonWriter(int indent = 0) : indent_(indent) {}

  JsonWriter& begin_object();
  JsonWriter& end_object();
  JsonWriter& begin_array();
  JsonWriter& end_array();
  /// Next member name (only inside an object).
  JsonWriter& key(std::string_view name);
  JsonWriter& value(std::string_view s);
  JsonWriter& value(const char* s) { return value(std::string_view(s)); }
  JsonWriter& value(const std::string& s) { return value(std::string_view(s)); }
  JsonWriter& value(double v);
  /// Writes `v` with at most `decimals` digits after the point (trailing zeros trimmed).
  JsonWriter& value_fixed(double v, int decimals);
  JsonWriter& value(float v) { return value(static_cast<double>(v)); }
  JsonWriter& value(std::int64_t v);
  JsonWriter& value(int v) { return value(static_cast<std::int64_t>(v)); }
  JsonWriter& value(std::uint64_t v);
  JsonWriter& value(unsigned v) { return value(static_cast<std::uint64_t>(v)); }
  JsonWriter& value(bool v);
  JsonWriter& null();

  /// The document so far; complete() tells whether every object / array was closed.
  [[nodiscard]] const std::string& str() const { return out_; }
  [[nodiscard]] bool complete() const { return stack_.empty() && wrote_root_; }

 private:
  enum class Scope { kObject, kArray };
  struct Level {
    Scope scope;
    bool first = true;
    bool key_pending = false;
  };
  void before_value();
  void newline();
  void raw(std::string_view token);

  std::string out_;
  std::vector<Level> stack_;
  int indent_ = 0;
  bool wrote_root_ = false;
};

/// `s` as a quoted, escaped JSON string.
[[nodiscard]] std::string json_quote(std::string_view s);

}  // namespace semfuse::io
