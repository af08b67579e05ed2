// `semfuse view --data DIR | --live`: the browser viewer on a finished run's output folder (its
// map, overlays and stage table), or on a simulated flight flown in real time.

#include <spdlog/spdlog.h>

#include "commands.hpp"
#include "demo.hpp"
#include "live_view.hpp"
#include "semfuse/io/taxonomy_yaml.hpp"
#include "semfuse/viewer/run_folder.hpp"

namespace semfuse::app {

namespace {

struct ViewCommandOptions {
  std::string data;
  std::string taxonomy_file;
  bool live = false;
  DemoOptions demo;  // --live: the flight (its view options are the command's)
};

void serve_folder(const ViewCommandOptions& o) {
  const Taxonomy tax =
      o.taxonomy_file.empty() ? io::default_taxonomy() : io::load_taxonomy(o.taxonomy_file);
  auto state = viewer::open_run_folder(o.data, tax);
  spdlog::info("viewer: {} — the map, the newest overlays, the stage table", o.data);
  LiveView live(o.demo.view, std::move(state), o.data);
  live.serve_until_done();
}

void run_view(ViewCommandOptions o) {
  if (o.live == !o.data.empty()) throw UsageError("give one of --data DIR and --live");
  if (!o.data.empty()) return serve_folder(o);
  o.demo.view.view = true;
  o.demo.realtime = true;
  run_demo(o.demo);
}

}  // namespace

void add_view_command(CLI::App& app) {
  auto opt = std::make_shared<ViewCommandOptions>();
  opt->demo.seconds = 60.0;
  opt->demo.out = "semfuse-live";
  CLI::App* cmd = app.add_subcommand(
      "view",
      "Serve the browser viewer: the fused overlays, the semantic map in 3D, detected people and "
      "the stage rates, of a finished run's output folder (--data) or of a simulated flight "
      "flown in real time (--live)");
  cmd->add_option("--data", opt->data, "A run's output folder (semfuse run / demo --out)")
      ->check(CLI::ExistingDirectory);
  cmd->add_option("--taxonomy", opt->taxonomy_file, "Taxonomy YAML of that run (default: built-in)")
      ->check(CLI::ExistingFile);
  cmd->add_flag("--live", opt->live,
                "Fly the built-in simulated scene in real time and show it as it is processed");
  cmd->add_option("--seconds", opt->demo.seconds, "--live: length of the flight (s)")
      ->check(CLI::Range(1.0, 3600.0))
      ->capture_default_str();
  cmd->add_option("--out", opt->demo.out, "--live: output folder of the flight")
      ->capture_default_str();
  cmd->add_flag("--no-progress", opt->demo.no_progress, "No progress output");
  add_view_options(*cmd, opt->demo.view, false);
  cmd->callback([opt] { run_view(*opt); });
}

}  // namespace semfuse::app
