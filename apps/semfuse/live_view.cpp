#include "live_view.hpp"

#include <spdlog/spdlog.h>

#include <chrono>
#include <csignal>
#include <thread>

#include "commands.hpp"
#include "semfuse/viewer/viewer_sink.hpp"
#include "semfuse/viewer/web_paths.hpp"
#ifdef SEMFUSE_HAVE_VIEWER
#include "viewer_server.hpp"
#endif

namespace semfuse::app {
namespace fs = std::filesystem;

void add_view_options(CLI::App& cmd, ViewOptions& o, bool with_flag) {
  if (with_flag) {
    cmd.add_flag("--view", o.view,
                 "Serve the browser viewer while the pipeline runs, and after it until Ctrl-C "
                 "(or --view-seconds)");
  }
  cmd.add_option("--bind", o.bind,
                 "Viewer address ADDR:PORT (loopback by default; any other address needs --token)")
      ->capture_default_str();
  cmd.add_option("--token", o.token, "Viewer access token (required off loopback)");
  cmd.add_option("--view-seconds", o.view_seconds,
                 "Stop serving this many seconds after the run ends (default: at Ctrl-C)")
      ->check(CLI::NonNegativeNumber);
}

#ifdef SEMFUSE_HAVE_VIEWER

namespace {

// Set by SIGINT / SIGTERM while the viewer serves after a run: a signal handler can only
// reach a flag of static storage.
volatile std::sig_atomic_t g_stop_serving = 0;

extern "C" void on_stop_signal(int /*signal*/) { g_stop_serving = 1; }

}  // namespace

struct LiveView::Impl {
  std::unique_ptr<viewer::ViewerState> state;
  viewer::ViewerSink sink;
  web::ViewerServer server;
  double view_seconds;

  Impl(const ViewOptions& o, std::unique_ptr<viewer::ViewerState> s, const fs::path& data_dir)
      : state(std::move(s)),
        sink(*state),
        server(*state, server_options(o, data_dir)),
        view_seconds(o.view_seconds) {}

  static web::ServerOptions server_options(const ViewOptions& o, const fs::path& data_dir) {
    web::ServerOptions so;
    try {
      so.bind = viewer::parse_bind(o.bind);
    } catch (const InputError& e) {
      throw UsageError(e.what());
    }
    if (!viewer::is_loopback(so.bind.host) && o.token.empty()) {
      throw UsageError("--bind " + o.bind + " is not a loopback address: give a --token too");
    }
    so.token = o.token;
    so.page_dir = web::default_page_dir();
    so.three_dir = web::default_three_dir();
    so.data_dir = data_dir;
    return so;
  }
};

LiveView::LiveView(const ViewOptions& o, std::unique_ptr<viewer::ViewerState> state,
                   const fs::path& data_dir)
    : impl_(std::make_unique<Impl>(o, std::move(state), data_dir)) {
  spdlog::info("viewer: open {} in a browser", impl_->server.url());
}

void LiveView::attach(pipeline::RunOptions& run) {
  run.extra_sinks.push_back(&impl_->sink);
  run.map_updates = true;
}

void LiveView::serve_until_done() {
  impl_->sink.flush();
  spdlog::info("viewer: the run ended; still serving {} ({})", impl_->server.url(),
               impl_->view_seconds >= 0 ? fmt::format("for {} s", impl_->view_seconds)
                                        : std::string("Ctrl-C stops"));
  g_stop_serving = 0;
  auto* previous_int = std::signal(SIGINT, on_stop_signal);
  auto* previous_term = std::signal(SIGTERM, on_stop_signal);
  const auto end = std::chrono::steady_clock::now() +
                   std::chrono::duration<double>(std::max(0.0, impl_->view_seconds));
  while (g_stop_serving == 0 &&
         (impl_->view_seconds < 0 || std::chrono::steady_clock::now() < end)) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  std::signal(SIGINT, previous_int);
  std::signal(SIGTERM, previous_term);
  impl_->server.stop();
}

#else

struct LiveView::Impl {};

LiveView::LiveView(const ViewOptions&, std::unique_ptr<viewer::ViewerState>, const fs::path&) {
  throw UsageError(
      "this semfuse was built without the viewer: install libcpp-httplib-dev (Debian) and "
      "rebuild (cmake option SEMFUSE_VIEWER)");
}
void LiveView::attach(pipeline::RunOptions&) {}
void LiveView::serve_until_done() {}

#endif

LiveView::~LiveView() = default;

std::unique_ptr<LiveView> maybe_live_view(const ViewOptions& o, const Taxonomy& taxonomy,
                                          double voxel_size_m, const fs::path& out_dir,
                                          const std::string& source) {
  if (!o.view) return nullptr;
  return std::make_unique<LiveView>(
      o, std::make_unique<viewer::ViewerState>(taxonomy, voxel_size_m, source), out_dir);
}

}  // namespace semfuse::app
