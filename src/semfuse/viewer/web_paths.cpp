#include "semfuse/viewer/web_paths.hpp"

#include <algorithm>
#include <charconv>
#include <system_error>

#include "semfuse/core/error.hpp"

namespace semfuse::viewer {
namespace fs = std::filesystem;

namespace {

/// True when every segment is a plain name (no "", ".", "..") and no character is unsafe.
bool plain_relative(std::string_view path) {
  if (path.empty() || path.front() == '/') return false;
  if (path.find('\\') != std::string_view::npos || path.find('\0') != std::string_view::npos) {
    return false;
  }
  std::size_t start = 0;
  while (start <= path.size()) {
    const std::size_t end = std::min(path.find('/', start), path.size());
    const std::string_view seg = path.substr(start, end - start);
    if (seg.empty() || seg == "." || seg == "..") return false;
    start = end + 1;
  }
  return true;
}

/// True when `p` is `root` or lies below it (both canonical).
bool inside(const fs::path& root, const fs::path& p) {
  const auto [r, q] = std::mismatch(root.begin(), root.end(), p.begin(), p.end());
  return r == root.end();
}

}  // namespace

std::optional<fs::path> resolve_under(const fs::path& root, std::string_view request_path) {
  if (!plain_relative(request_path)) return std::nullopt;
  std::error_code ec;
  const fs::path root_c = fs::canonical(root, ec);
  if (ec) return std::nullopt;
  // canonical() follows every symlink, so a link pointing out of the folder is caught here.
  const fs::path file = fs::canonical(root_c / fs::path(std::string(request_path)), ec);
  if (ec || !inside(root_c, file) || !fs::is_regular_file(file, ec)) return std::nullopt;
  return file;
}

std::string mime_type(const fs::path& file) {
  const std::string ext = file.extension().string();
  if (ext == ".html") return "text/html; charset=utf-8";
  if (ext == ".js") return "text/javascript; charset=utf-8";
  if (ext == ".css") return "text/css; charset=utf-8";
  if (ext == ".json") return "application/json";
  if (ext == ".png") return "image/png";
  if (ext == ".jpg" || ext == ".jpeg") return "image/jpeg";
  if (ext == ".md" || ext == ".txt") return "text/plain; charset=utf-8";
  return "application/octet-stream";
}

BindAddress parse_bind(std::string_view text, std::string_view what) {
  const std::size_t colon = text.rfind(':');
  ensure<InputError>(colon != std::string_view::npos,
                     "{} '{}': expected ADDR:PORT (e.g. 127.0.0.1:8080)", what, text);
  BindAddress b;
  std::string_view host = text.substr(0, colon);
  if (host.size() >= 2 && host.front() == '[' && host.back() == ']') {
    host = host.substr(1, host.size() - 2);
  }
  if (!host.empty()) b.host = std::string(host);
  const std::string_view port = text.substr(colon + 1);
  const auto [end, err] = std::from_chars(port.data(), port.data() + port.size(), b.port);
  ensure<InputError>(
      err == std::errc() && end == port.data() + port.size() && b.port >= 0 && b.port <= 65535,
      "{} '{}': the port must be a number in 0–65535", what, text);
  return b;
}

bool is_loopback(std::string_view host) {
  return host == "localhost" || host == "::1" || host.rfind("127.", 0) == 0;
}

bool token_matches(std::string_view expected, std::string_view given) {
  unsigned diff = expected.size() == given.size() ? 0u : 1u;
  for (std::size_t i = 0; i < expected.size(); ++i) {
    const char g = i < given.size() ? given[i] : '\0';
    diff |= static_cast<unsigned>(static_cast<unsigned char>(expected[i] ^ g));
  }
  return diff == 0 && !expected.empty();
}

}  // namespace semfuse::viewer
