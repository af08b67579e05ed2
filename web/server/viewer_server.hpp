#pragma once
/// The viewer's HTTP front-end (cpp-httplib): serves the page (web/), three.js from its installed
/// folder (/three/...), the live state (/api/...) and the files of one output folder (/files/...),
/// nothing else. Every response is a finished byte string taken from the ViewerState; connections
/// run on a bounded pool with read/write timeouts, so slow or stuck browsers only hold their own
/// thread and never the pipeline. See docs/viewer.md for the routes.

#include <filesystem>
#include <memory>
#include <string>

#include "semfuse/viewer/viewer_state.hpp"
#include "semfuse/viewer/web_paths.hpp"

namespace semfuse::web {

/// Where the server listens and what it may read.
struct ServerOptions {
  viewer::BindAddress bind;
  /// Required on every request when not empty (?token=T, or "Authorization: Bearer T");
  /// a non-loopback address refuses to start without one.
  std::string token;
  std::filesystem::path page_dir;   ///< web/ (index.html, viewer.js, viewer.css)
  std::filesystem::path three_dir;  ///< three.js's folder (Debian's libjs-three)
  std::filesystem::path data_dir;   ///< the output folder served under /files/ (empty: none)
  int threads = 8;                  ///< connections served at once
  int timeout_s = 5;                ///< read / write timeout of a connection
};

/// The default page folder (SEMFUSE_WEB_DIR, else the source tree's web/) and three.js folder
/// (SEMFUSE_THREE_DIR, else the one found at configure time).
[[nodiscard]] std::filesystem::path default_page_dir();
[[nodiscard]] std::filesystem::path default_three_dir();

class ViewerServer {
 public:
  /// Binds and starts serving on a thread of its own. Throws InputError when the address cannot
  /// be bound, or is not loopback and no token is given.
  ViewerServer(const viewer::ViewerState& state, ServerOptions options);
  ~ViewerServer();
  ViewerServer(const ViewerServer&) = delete;
  ViewerServer& operator=(const ViewerServer&) = delete;

  /// The bound port (the free one picked when asked for port 0).
  [[nodiscard]] int port() const { return port_; }
  /// The page's address (with the token when there is one).
  [[nodiscard]] std::string url() const;
  /// Stops listening and closes the connections (also done by the destructor).
  void stop();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  int port_ = 0;
};

}  // namespace semfuse::web
