#pragma once
/// The viewer's security rules, kept apart from the HTTP library so that they are tested alone:
/// which file a request may read (never one outside the served folder), the bind address and
/// whether it is loopback, the access token.

#include <filesystem>
#include <optional>
#include <string>
#include <string_view>

namespace semfuse::viewer {

/// The regular file under `root` that the (already percent-decoded) request path names, or
/// nullopt when it names none: a `..` segment, an absolute path, a backslash or NUL, a symlink
/// leading out of `root`, a folder or a missing file.
[[nodiscard]] std::optional<std::filesystem::path> resolve_under(const std::filesystem::path& root,
                                                                 std::string_view request_path);

/// The Content-Type of a served file, from its extension.
[[nodiscard]] std::string mime_type(const std::filesystem::path& file);

/// An address to listen on.
struct BindAddress {
  std::string host = "127.0.0.1";
  int port = 8080;  ///< 0: any free port
};

/// Parses "ADDR:PORT", "[v6]:PORT" or ":PORT" (loopback); throws InputError naming `what`.
[[nodiscard]] BindAddress parse_bind(std::string_view text, std::string_view what = "--bind");

/// True for 127.0.0.0/8, ::1 and "localhost".
[[nodiscard]] bool is_loopback(std::string_view host);

/// Compares a given token with the expected one in time independent of where they differ.
[[nodiscard]] bool token_matches(std::string_view expected, std::string_view given);

}  // namespace semfuse::viewer
