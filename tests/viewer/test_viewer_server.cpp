// The HTTP front-end as a browser or an attacker sees it: raw requests on a socket (so that
// nothing normalises the paths on the way), unknown paths, traversal attempts, tokens, and many
// slow clients that must not stall the sink feeding the state.

#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <string>
#include <vector>

#include "semfuse/core/error.hpp"
#include "semfuse/io/atomic_file.hpp"
#include "semfuse/io/taxonomy_yaml.hpp"
#include "semfuse/viewer/viewer_sink.hpp"
#include "viewer_server.hpp"

namespace semfuse::web {
namespace {
namespace fs = std::filesystem;

/// A connected socket to 127.0.0.1:port (closed on destruction).
class Socket {
 public:
  explicit Socket(int port) : fd_(::socket(AF_INET, SOCK_STREAM, 0)) {
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(static_cast<std::uint16_t>(port));
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    connected_ = ::connect(fd_, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0;
    timeval tv{10, 0};
    ::setsockopt(fd_, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
  }
  ~Socket() { ::close(fd_); }
  Socket(const Socket&) = delete;
  Socket& operator=(const Socket&) = delete;
  [[nodiscard]] bool connected() const { return connected_; }
  void send(const std::string& s) const { (void)::send(fd_, s.data(), s.size(), MSG_NOSIGNAL); }
  [[nodiscard]] std::string read_all() const {
    std::string out;
    char buf[4096];
    for (ssize_t n; (n = ::recv(fd_, buf, sizeof buf, 0)) > 0;) out.append(buf, n);
    return out;
  }

 private:
  int fd_;
  bool connected_ = false;
};

/// Status code and body of one request sent as is.
struct Reply {
  int status = 0;
  std::string body;
};

Reply request(int port, const std::string& target, const std::string& headers = {}) {
  Socket s(port);
  s.send("GET " + target + " HTTP/1.1\r\nHost: localhost\r\nConnection: close\r\n" + headers +
         "\r\n");
  const std::string r = s.read_all();
  Reply reply;
  if (r.size() > 12) reply.status = std::stoi(r.substr(9, 3));
  const auto head_end = r.find("\r\n\r\n");
  if (head_end != std::string::npos) reply.body = r.substr(head_end + 4);
  return reply;
}

class ViewerServerTest : public ::testing::Test {
 protected:
  void SetUp() override {
    // One folder per test: ctest runs the cases of this fixture in parallel processes.
    root_ = fs::temp_directory_path() /
            ("semfuse_viewer_server_" +
             std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()));
    fs::remove_all(root_);
    io::write_file_atomic(root_ / "page" / "index.html", "<html>viewer</html>");
    io::write_file_atomic(root_ / "page" / "viewer.js", "// js");
    io::write_file_atomic(root_ / "three" / "build" / "three.min.js", "// three");
    io::write_file_atomic(root_ / "out" / "metrics.json", "{}");
    io::write_file_atomic(root_ / "secret.txt", "secret");
    fs::create_symlink(root_ / "secret.txt", root_ / "out" / "link.txt");
    options_.bind = {"127.0.0.1", 0};
    options_.page_dir = root_ / "page";
    options_.three_dir = root_ / "three";
    options_.data_dir = root_ / "out";
    options_.timeout_s = 1;
  }
  void TearDown() override {
    std::error_code ec;
    fs::remove_all(root_, ec);
  }
  fs::path root_;
  ServerOptions options_;
  viewer::ViewerState state_{io::default_taxonomy(), 0.25, "test"};
};

TEST_F(ViewerServerTest, ServesThePageTheStateAndTheFolderAndNothingElse) {
  ViewerServer server(state_, options_);
  const int port = server.port();
  EXPECT_EQ(request(port, "/").body, "<html>viewer</html>");
  EXPECT_EQ(request(port, "/viewer.js").status, 200);
  EXPECT_EQ(request(port, "/three/build/three.min.js").body, "// three");
  EXPECT_EQ(request(port, "/files/metrics.json").body, "{}");
  EXPECT_NE(request(port, "/api/summary").body.find("\"classes\""), std::string::npos);
  EXPECT_EQ(request(port, "/api/map?since=0").body.substr(0, 4), "SFVM");
  EXPECT_EQ(request(port, "/api/image/0").status, 404);  // no frame yet
  for (const char* unknown : {"/nope", "/api/nope", "/files/nope.json", "/files/", "/three/"}) {
    EXPECT_EQ(request(port, unknown).status, 404) << unknown;
  }
}

TEST_F(ViewerServerTest, TraversalAttemptsNeverReachAFileOutsideTheFolders) {
  ViewerServer server(state_, options_);
  for (const char* attack :
       {"/files/../secret.txt", "/files/%2e%2e/secret.txt", "/files/%2E%2E%2Fsecret.txt",
        "/files/..%2fsecret.txt", "/files//etc/passwd", "/files/%2fetc%2fpasswd", "/files/link.txt",
        "/../secret.txt", "/%2e%2e/secret.txt", "/three/../../secret.txt",
        "/files/%252e%252e/secret.txt", "/files/metrics.json%00.png", "/files/..\\secret.txt"}) {
    const Reply r = request(server.port(), attack);
    EXPECT_EQ(r.body.find("secret"), std::string::npos) << attack;
    EXPECT_GE(r.status, 400) << attack;
  }
}

TEST_F(ViewerServerTest, ATokenIsRequiredWhenSetAndOffLoopback) {
  options_.token = "s3cret";
  ViewerServer server(state_, options_);
  EXPECT_EQ(request(server.port(), "/api/summary").status, 401);
  EXPECT_EQ(request(server.port(), "/api/summary?token=wrong").status, 403);
  EXPECT_EQ(request(server.port(), "/", "Authorization: Bearer nope\r\n").status, 403);
  EXPECT_EQ(request(server.port(), "/api/summary?token=s3cret").status, 200);
  EXPECT_EQ(request(server.port(), "/", "Authorization: Bearer s3cret\r\n").status, 200);
  EXPECT_NE(server.url().find("?token=s3cret"), std::string::npos);

  ServerOptions open = options_;
  open.bind = {"0.0.0.0", 0};
  open.token.clear();
  EXPECT_THROW(ViewerServer(state_, open), InputError);
}

TEST_F(ViewerServerTest, ManySlowClientsNeitherStallTheSinkNorKeepTheServerDown) {
  ViewerServer server(state_, options_);
  viewer::ViewerSink sink(state_);
  // More stuck connections than the server has threads: each sends half a request and waits.
  std::vector<std::unique_ptr<Socket>> stuck;
  for (int i = 0; i < 3 * options_.threads; ++i) {
    stuck.push_back(std::make_unique<Socket>(server.port()));
    ASSERT_TRUE(stuck.back()->connected());
    stuck.back()->send("GET /api/map?since=0 HTTP/1.1\r\nHost: x\r\n");
  }
  const auto t0 = std::chrono::steady_clock::now();
  constexpr int kUpdates = 300;
  for (int i = 0; i < kUpdates; ++i) {
    std::vector<map::VoxelInfo> changed(1);
    changed[0].index = {i, 0, 0};
    changed[0].probabilities.assign(15, 1.f / 15);
    pipeline::MapUpdate u;
    u.changed = &changed;
    sink.on_map(u);
  }
  const double sink_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  // The stuck clients would hold a blocking design for their 1 s timeout each, at least.
  EXPECT_LT(sink_s, 0.5) << "the sink waited on the HTTP side";
  sink.flush();
  EXPECT_EQ(state_.voxel_counts_by_class()[0], static_cast<std::size_t>(kUpdates));
  // Once the stuck connections time out, a browser is served again.
  const Reply r = request(server.port(), "/api/summary");
  EXPECT_EQ(r.status, 200);
  EXPECT_NE(r.body.find("\"voxels\":300"), std::string::npos);
}

}  // namespace
}  // namespace semfuse::web
