#include "semfuse/core/taxonomy.hpp"

#include <algorithm>
#include <unordered_set>

#include "semfuse/core/error.hpp"

namespace semfuse {

Taxonomy::Taxonomy(std::vector<ClassInfo> classes, std::string name)
    : classes_(std::move(classes)), name_(std::move(name)) {
  ensure<InputError>(!classes_.empty(), "taxonomy '{}' has no classes", name_);
  ensure<InputError>(classes_.size() <= 255, "taxonomy '{}' has {} classes, at most 255 allowed",
                     name_, classes_.size());
  std::unordered_set<std::string> seen;
  for (const ClassInfo& c : classes_) {
    ensure<InputError>(!c.name.empty(), "taxonomy '{}': a class has an empty name", name_);
    ensure<InputError>(seen.insert(c.name).second, "taxonomy '{}': duplicate class '{}'", name_,
                       c.name);
    ensure<InputError>(c.smoothing_alpha >= 0.f && c.smoothing_alpha <= 1.f,
                       "taxonomy '{}': class '{}' has smoothing_alpha {} outside [0, 1]", name_,
                       c.name, c.smoothing_alpha);
  }
}

std::optional<Label> Taxonomy::find(std::string_view name) const {
  for (std::size_t i = 0; i < classes_.size(); ++i) {
    if (classes_[i].name == name) return static_cast<Label>(i);
  }
  return std::nullopt;
}

Label Taxonomy::index_of(std::string_view name) const {
  if (auto i = find(name)) return *i;
  fail<InputError>("unknown class '{}' (taxonomy '{}' has: {})", name, name_, names_joined());
}

std::optional<Label> Taxonomy::ignore_label() const {
  for (std::size_t i = 0; i < classes_.size(); ++i) {
    if (classes_[i].ignore_in_eval) return static_cast<Label>(i);
  }
  return std::nullopt;
}

std::vector<float> Taxonomy::smoothing_alphas() const {
  std::vector<float> a;
  a.reserve(classes_.size());
  for (const ClassInfo& c : classes_) a.push_back(c.smoothing_alpha);
  return a;
}

std::string Taxonomy::names_joined() const {
  std::string s;
  for (std::size_t i = 0; i < classes_.size(); ++i) {
    if (i) s += ", ";
    s += classes_[i].name;
  }
  return s;
}

std::uint64_t Taxonomy::fingerprint() const {
  std::uint64_t h = 1469598103934665603ull;  // FNV-1a over "name\0name\0..."
  for (const ClassInfo& c : classes_) {
    for (char ch : c.name) h = (h ^ static_cast<unsigned char>(ch)) * 1099511628211ull;
    h = (h ^ 0u) * 1099511628211ull;
  }
  return h;
}

LabelMapping::LabelMapping(std::vector<std::string> native_names,
                           std::vector<std::optional<Label>> targets, std::size_t taxonomy_size)
    : native_names_(std::move(native_names)),
      targets_(std::move(targets)),
      taxonomy_size_(taxonomy_size) {
  ensure<InputError>(native_names_.size() == targets_.size(),
                     "label mapping: {} native names but {} targets", native_names_.size(),
                     targets_.size());
  for (std::size_t i = 0; i < targets_.size(); ++i) {
    ensure<InputError>(!targets_[i] || *targets_[i] < taxonomy_size_,
                       "label mapping: native class '{}' maps to index {} of a {}-class taxonomy",
                       native_names_[i], targets_[i] ? *targets_[i] : 0, taxonomy_size_);
    maps_every_class_ = maps_every_class_ && targets_[i].has_value();
  }
}

void LabelMapping::apply(const float* native, float* out) const {
  std::fill(out, out + taxonomy_size_, 0.f);
  for (std::size_t i = 0; i < targets_.size(); ++i) {
    if (targets_[i]) out[*targets_[i]] += native[i];
  }
  normalize(out, taxonomy_size_);
}

ClassProbabilities LabelMapping::apply(const ClassProbabilities& native) const {
  ensure<InputError>(native.classes() == native_size(),
                     "label mapping expects {} native classes, got probabilities with {}",
                     native_size(), native.classes());
  ClassProbabilities out(native.rows(), taxonomy_size_);
  for (std::size_t r = 0; r < native.rows(); ++r) apply(native.row(r), out.row(r));
  return out;
}

}  // namespace semfuse
