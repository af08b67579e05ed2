#pragma once
/// The project taxonomy (class names, colours, per-class parameters) and mappings from a
/// model's native classes into it. Both are runtime data; io/ loads them from YAML.

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "semfuse/core/probabilities.hpp"

namespace semfuse {

/// An 8-bit RGB colour.
struct Rgb {
  std::uint8_t r = 0, g = 0, b = 0;
  friend bool operator==(const Rgb&, const Rgb&) = default;
};

/// One class of the taxonomy.
struct ClassInfo {
  std::string name;
  Rgb color;
  /// Temporal smoothing weight α of paper eq. 4 (1 = no smoothing, follow the current frame).
  float smoothing_alpha = 0.5f;
  /// Excluded from IoU / mIoU (e.g. "unlabeled").
  bool ignore_in_eval = false;
  /// Potentially moving (person, vehicles): used by detection fusion and the map's change handling.
  bool dynamic = false;
};

/// The ordered list of classes; index = Label.
class Taxonomy {
 public:
  Taxonomy() = default;
  /// Throws InputError on an empty list, duplicate names or more than 255 classes.
  explicit Taxonomy(std::vector<ClassInfo> classes, std::string name = "custom");

  [[nodiscard]] std::size_t size() const { return classes_.size(); }
  [[nodiscard]] const std::string& name() const { return name_; }
  [[nodiscard]] const ClassInfo& operator[](std::size_t i) const { return classes_[i]; }
  [[nodiscard]] const std::vector<ClassInfo>& classes() const { return classes_; }
  /// Index of the class with this name, if any.
  [[nodiscard]] std::optional<Label> find(std::string_view name) const;
  /// Index of the class with this name; throws InputError listing the known names otherwise.
  [[nodiscard]] Label index_of(std::string_view name) const;
  /// Index of the first class with ignore_in_eval (the "unlabeled" class), if any.
  [[nodiscard]] std::optional<Label> ignore_label() const;
  /// Per-class α of eq. 4, in class order.
  [[nodiscard]] std::vector<float> smoothing_alphas() const;
  /// Comma-separated class names (for messages and file headers).
  [[nodiscard]] std::string names_joined() const;
  /// A 64-bit fingerprint of names and order (stored in map files to refuse other taxonomies).
  [[nodiscard]] std::uint64_t fingerprint() const;

 private:
  std::vector<ClassInfo> classes_;
  std::string name_ = "custom";
};

/// Maps a model's native classes into the taxonomy. Probabilities of native classes that map to
/// the same taxonomy class add up; native classes mapped to nothing are dropped and the row is
/// renormalised.
class LabelMapping {
 public:
  LabelMapping() = default;
  /// native_names[i] maps to targets[i] (std::nullopt = dropped).
  LabelMapping(std::vector<std::string> native_names, std::vector<std::optional<Label>> targets,
               std::size_t taxonomy_size);

  [[nodiscard]] std::size_t native_size() const { return native_names_.size(); }
  [[nodiscard]] std::size_t taxonomy_size() const { return taxonomy_size_; }
  [[nodiscard]] const std::vector<std::string>& native_names() const { return native_names_; }
  [[nodiscard]] std::optional<Label> target(std::size_t native) const {
    return targets_.at(native);
  }
  /// True when no native class is dropped: apply() then only adds rows up (no renormalisation
  /// of a normalised row is needed, and it commutes with means of rows).
  [[nodiscard]] bool maps_every_class() const { return maps_every_class_; }

  /// Native probability row (native_size values) → taxonomy row (taxonomy_size values).
  void apply(const float* native, float* out) const;
  /// Native N×Cn → taxonomy N×C.
  [[nodiscard]] ClassProbabilities apply(const ClassProbabilities& native) const;

 private:
  std::vector<std::string> native_names_;
  std::vector<std::optional<Label>> targets_;
  std::size_t taxonomy_size_ = 0;
  bool maps_every_class_ = true;
};

}  // namespace semfuse
