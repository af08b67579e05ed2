#pragma once
/// A small JSON value type for writing metrics and reports (objects keep insertion order, so
/// files diff cleanly run to run). Reading JSON back is done with yaml-cpp (JSON ⊂ YAML 1.2).

#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <utility>
#include <variant>
#include <vector>

namespace semfuse::io {

/// A JSON value: null, bool, number, string, array or object (insertion-ordered).
class Json {
 public:
  using Array = std::vector<Json>;
  using Object = std::vector<std::pair<std::string, Json>>;

  Json() = default;
  Json(std::nullptr_t) {}                                 // NOLINT(google-explicit-constructor)
  Json(bool b) : value_(b) {}                             // NOLINT
  Json(double d) : value_(d) {}                           // NOLINT
  Json(float d) : value_(static_cast<double>(d)) {}       // NOLINT
  Json(int i) : value_(static_cast<std::int64_t>(i)) {}   // NOLINT
  Json(long i) : value_(static_cast<std::int64_t>(i)) {}  // NOLINT
  Json(long long i) : value_(static_cast<std::int64_t>(i)) {}           // NOLINT
  Json(unsigned i) : value_(static_cast<std::int64_t>(i)) {}            // NOLINT
  Json(unsigned long i) : value_(static_cast<std::int64_t>(i)) {}       // NOLINT
  Json(unsigned long long i) : value_(static_cast<std::int64_t>(i)) {}  // NOLINT
  Json(const char* s) : value_(std::string(s)) {}                       // NOLINT
  Json(std::string s) : value_(std::move(s)) {}                         // NOLINT
  Json(Array a) : value_(std::move(a)) {}                               // NOLINT
  Json(Object o) : value_(std::move(o)) {}                              // NOLINT

  /// An empty object.
  [[nodiscard]] static Json object() { return Json(Object{}); }
  /// An empty array.
  [[nodiscard]] static Json array() { return Json(Array{}); }

  [[nodiscard]] bool is_object() const { return std::holds_alternative<Object>(value_); }
  [[nodiscard]] bool is_array() const { return std::holds_alternative<Array>(value_); }
  [[nodiscard]] bool is_null() const { return std::holds_alternative<std::monostate>(value_); }

  /// Member `key` of an object (created as null if absent; a null value becomes an object).
  Json& operator[](const std::string& key);
  /// Appends to an array (a null value becomes an array).
  void push_back(Json v);
  /// Number of members / elements (0 for scalars).
  [[nodiscard]] std::size_t size() const;

  /// Serialises; indent < 0 gives one line. Non-finite numbers are written as null.
  [[nodiscard]] std::string dump(int indent = 2) const;

 private:
  void dump_to(std::string& out, int indent, int depth) const;
  std::variant<std::monostate, bool, double, std::int64_t, std::string, Array, Object> value_;
};

/// Escapes a string for JSON (without the quotes).
[[nodiscard]] std::string json_escape(const std::string& s);

}  // namespace semfuse::io
