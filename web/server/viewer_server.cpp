#include "viewer_server.hpp"

#include <fmt/format.h>
#include <httplib.h>

#include <cstdlib>
#include <fstream>
#include <sstream>
#include <thread>

#include "semfuse/core/error.hpp"

namespace semfuse::web {
namespace fs = std::filesystem;
using httplib::Request;
using httplib::Response;

namespace {

void send_text(Response& res, int status, const std::string& text) {
  res.status = status;
  res.set_content(text + "\n", "text/plain; charset=utf-8");
}

void send_file(Response& res, const std::optional<fs::path>& file) {
  if (!file) return send_text(res, 404, "not found");
  std::ifstream in(*file, std::ios::binary);
  if (!in) return send_text(res, 404, "not found");
  std::ostringstream ss;
  ss << in.rdbuf();
  res.set_content(ss.str(), viewer::mime_type(*file).c_str());
}

/// The token a request carries: ?token=T or "Authorization: Bearer T".
std::string token_of(const Request& req) {
  if (req.has_param("token")) return req.get_param_value("token");
  const std::string auth = req.get_header_value("Authorization");
  return auth.rfind("Bearer ", 0) == 0 ? auth.substr(7) : std::string();
}

std::uint64_t since_of(const Request& req) {
  try {
    return req.has_param("since") ? std::stoull(req.get_param_value("since")) : 0;
  } catch (const std::exception&) {
    return 0;  // a malformed number asks for everything, which is always a correct answer
  }
}

}  // namespace

fs::path default_page_dir() {
  if (const char* env = std::getenv("SEMFUSE_WEB_DIR"); env && *env) return env;
  return fs::path(SEMFUSE_SOURCE_DIR) / "web";
}

fs::path default_three_dir() {
  if (const char* env = std::getenv("SEMFUSE_THREE_DIR"); env && *env) return env;
  return SEMFUSE_THREE_DIR;
}

struct ViewerServer::Impl {
  const viewer::ViewerState& state;
  ServerOptions o;
  httplib::Server server;
  std::thread thread;

  Impl(const viewer::ViewerState& s, ServerOptions opt) : state(s), o(std::move(opt)) {}

  httplib::Server::HandlerResponse check_token(const Request& req, Response& res) const {
    if (o.token.empty()) return httplib::Server::HandlerResponse::Unhandled;
    const std::string given = token_of(req);
    if (given.empty()) {
      send_text(res, 401, "this viewer needs its token: open the address with ?token=...");
    } else if (!viewer::token_matches(o.token, given)) {
      send_text(res, 403, "wrong token");
    } else {
      return httplib::Server::HandlerResponse::Unhandled;
    }
    return httplib::Server::HandlerResponse::Handled;
  }

  void add_api_routes() {
    server.Get("/api/summary", [this](const Request&, Response& res) {
      res.set_header("Cache-Control", "no-store");
      res.set_content(state.summary().dump(-1), "application/json");
    });
    server.Get("/api/map", [this](const Request& req, Response& res) {
      res.set_header("Cache-Control", "no-store");
      res.set_content(state.map_delta(since_of(req)), "application/octet-stream");
    });
    server.Get("/api/scan", [this](const Request&, Response& res) {
      res.set_header("Cache-Control", "no-store");
      res.set_content(state.scan_binary(), "application/octet-stream");
    });
    server.Get(R"(/api/image/(\d{1,4}))", [this](const Request& req, Response& res) {
      const auto image = state.image(std::stoul(req.matches[1].str()));
      if (!image) return send_text(res, 404, "no image of this camera yet");
      res.set_header("Cache-Control", "no-store");
      res.set_content(*image->bytes, image->mime.c_str());
    });
  }

  void add_file_routes() {
    server.Get(R"(/three/(.*))", [this](const Request& req, Response& res) {
      const auto file = viewer::resolve_under(o.three_dir, req.matches[1].str());
      if (!file && !fs::is_directory(o.three_dir)) {
        return send_text(res, 404, "three.js is not installed (Debian package libjs-three)");
      }
      send_file(res, file);
    });
    server.Get(R"(/files/(.*))", [this](const Request& req, Response& res) {
      if (o.data_dir.empty()) return send_text(res, 404, "no output folder is served");
      send_file(res, viewer::resolve_under(o.data_dir, req.matches[1].str()));
    });
    server.Get(R"(/(.*))", [this](const Request& req, Response& res) {
      const std::string path = req.matches[1].str();
      send_file(res, viewer::resolve_under(o.page_dir, path.empty() ? "index.html" : path));
    });
  }

  void configure() {
    const int threads = std::max(1, o.threads);
    server.new_task_queue = [threads] { return new httplib::ThreadPool(threads); };
    server.set_read_timeout(o.timeout_s, 0);
    server.set_write_timeout(o.timeout_s, 0);
    server.set_keep_alive_timeout(o.timeout_s);
    server.set_payload_max_length(64 * 1024);  // the viewer takes no uploads
    server.set_pre_routing_handler(
        [this](const Request& req, Response& res) { return check_token(req, res); });
    add_api_routes();
    add_file_routes();
  }
};

ViewerServer::ViewerServer(const viewer::ViewerState& state, ServerOptions options)
    : impl_(std::make_unique<Impl>(state, std::move(options))) {
  const ServerOptions& o = impl_->o;
  ensure<InputError>(viewer::is_loopback(o.bind.host) || !o.token.empty(),
                     "the viewer binds to {} (not loopback): give it a --token", o.bind.host);
  impl_->configure();
  port_ = o.bind.port == 0
              ? impl_->server.bind_to_any_port(o.bind.host)
              : (impl_->server.bind_to_port(o.bind.host, o.bind.port) ? o.bind.port : -1);
  ensure<InputError>(port_ > 0, "the viewer cannot listen on {}:{} (address in use or not local?)",
                     o.bind.host, o.bind.port);
  impl_->thread = std::thread([this] { impl_->server.listen_after_bind(); });
}

ViewerServer::~ViewerServer() { stop(); }

std::string ViewerServer::url() const {
  const std::string& host = impl_->o.bind.host;
  const std::string shown = host.find(':') != std::string::npos ? "[" + host + "]" : host;
  std::string u = fmt::format("http://{}:{}/", shown, port_);
  if (!impl_->o.token.empty()) u += "?token=" + impl_->o.token;
  return u;
}

void ViewerServer::stop() {
  if (!impl_->thread.joinable()) return;
  impl_->server.stop();
  impl_->thread.join();
}

}  // namespace semfuse::web
