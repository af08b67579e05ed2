// `semfuse taxonomy`: show and validate a taxonomy, and optionally a label mapping into it.

#include <fmt/format.h>

#include <memory>

#include "commands.hpp"
#include "semfuse/io/taxonomy_yaml.hpp"

namespace semfuse::app {

namespace {

struct TaxonomyOptions {
  std::string taxonomy_file;
  std::string mapping_file;
};

void run_taxonomy(const TaxonomyOptions& opt) {
  const Taxonomy taxonomy =
      opt.taxonomy_file.empty() ? io::default_taxonomy() : io::load_taxonomy(opt.taxonomy_file);
  fmt::print("taxonomy '{}' ({} classes{})\n", taxonomy.name(), taxonomy.size(),
             opt.taxonomy_file.empty() ? ", built-in" : ", from " + opt.taxonomy_file);
  fmt::print("{:>3}  {:<14} {:<13} {:>5}  {}\n", "idx", "name", "colour", "alpha", "flags");
  for (std::size_t i = 0; i < taxonomy.size(); ++i) {
    const ClassInfo& c = taxonomy[i];
    fmt::print("{:>3}  {:<14} #{:02x}{:02x}{:02x}       {:>5.2f}  {}{}\n", i, c.name, c.color.r,
               c.color.g, c.color.b, c.smoothing_alpha, c.dynamic ? "dynamic " : "",
               c.ignore_in_eval ? "ignored-in-eval" : "");
  }
  if (!opt.mapping_file.empty()) {
    const LabelMapping mapping = io::load_label_mapping(opt.mapping_file, taxonomy);
    fmt::print("\nmapping {} ({} native classes):\n", opt.mapping_file, mapping.native_size());
    for (std::size_t i = 0; i < mapping.native_size(); ++i) {
      const auto t = mapping.target(i);
      fmt::print("  {:>3} {:<20} -> {}\n", i, mapping.native_names()[i],
                 t ? taxonomy[*t].name : std::string("(dropped)"));
    }
  }
}

}  // namespace

void add_taxonomy_command(CLI::App& app) {
  auto opt = std::make_shared<TaxonomyOptions>();
  CLI::App* cmd = app.add_subcommand(
      "taxonomy", "Show and validate a taxonomy (default: built-in uav15) and a label mapping");
  cmd->add_option("--file", opt->taxonomy_file, "Taxonomy YAML file (default: built-in uav15)")
      ->check(CLI::ExistingFile);
  cmd->add_option("--mapping", opt->mapping_file,
                  "Label-mapping YAML (native model classes -> taxonomy) to validate and print")
      ->check(CLI::ExistingFile);
  cmd->callback([opt] { run_taxonomy(*opt); });
}

}  // namespace semfuse::app
