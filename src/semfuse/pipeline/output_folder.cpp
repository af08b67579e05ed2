#include "semfuse/pipeline/output_folder.hpp"

#include <fmt/format.h>
#include <spdlog/spdlog.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <ctime>
#include <vector>

#include "semfuse/core/error.hpp"
#include "semfuse/io/atomic_file.hpp"

namespace semfuse::pipeline {
namespace fs = std::filesystem;

namespace {

bool is_temporary(const fs::path& p) {
  const std::string name = p.filename().string();
  return name.size() > 1 && name[0] == '.' && name.find(".tmp-") != std::string::npos;
}

/// Top-level entries of `dir` (temporary files left out), split into a run's outputs and others.
struct Entries {
  std::vector<fs::path> outputs, foreign;
};

Entries list_entries(const fs::path& dir) {
  Entries e;
  const auto& known = kRunOutputNames;
  std::error_code ec;
  for (const auto& entry : fs::directory_iterator(dir, ec)) {
    const fs::path p = entry.path();
    if (is_temporary(p)) continue;
    const bool ours = std::find(known.begin(), known.end(), p.filename().string()) != known.end();
    (ours ? e.outputs : e.foreign).push_back(p);
  }
  ensure<InputError>(!ec, "--out '{}': cannot list the folder: {}", dir.string(), ec.message());
  return e;
}

std::string names(const std::vector<fs::path>& paths) {
  std::string s;
  for (std::size_t i = 0; i < paths.size() && i < 4; ++i) {
    s += (i ? ", " : "") + paths[i].filename().string();
  }
  return paths.size() > 4 ? fmt::format("{}, … ({} in all)", s, paths.size()) : s;
}

std::string utc_now() {
  const std::time_t t = std::chrono::system_clock::to_time_t(std::chrono::system_clock::now());
  std::tm tm{};
  gmtime_r(&t, &tm);
  return fmt::format("{:04d}-{:02d}-{:02d}T{:02d}:{:02d}:{:02d}Z", tm.tm_year + 1900, tm.tm_mon + 1,
                     tm.tm_mday, tm.tm_hour, tm.tm_min, tm.tm_sec);
}

}  // namespace

std::size_t remove_temporary_files(const fs::path& dir) {
  std::size_t n = 0;
  std::error_code ec;
  for (auto it = fs::recursive_directory_iterator(dir, ec); !ec && it != fs::end(it);
       it.increment(ec)) {
    if (it->is_regular_file(ec) && is_temporary(it->path()) && fs::remove(it->path(), ec)) ++n;
  }
  return n;
}

OutputFolder::OutputFolder(fs::path dir, bool overwrite, const std::string& command)
    : dir_(std::move(dir)) {
  std::error_code ec;
  const auto status = fs::status(dir_, ec);
  ensure<InputError>(!fs::exists(status) || fs::is_directory(status),
                     "--out '{}' exists and is not a folder", dir_.string());
  fs::create_directories(dir_, ec);
  ensure<InputError>(!ec, "--out '{}': cannot create the folder: {}", dir_.string(), ec.message());
  const Entries e = list_entries(dir_);
  ensure<InputError>(e.foreign.empty(),
                     "--out '{}' holds files that no semfuse run writes ({}): choose an empty or "
                     "new folder",
                     dir_.string(), names(e.foreign));
  ensure<InputError>(e.outputs.empty() || overwrite,
                     "--out '{}' holds the outputs of an earlier run ({}): --overwrite replaces "
                     "them, or choose an empty or new folder",
                     dir_.string(), names(e.outputs));
  if (const std::size_t n = remove_temporary_files(dir_); n > 0) {
    spdlog::info("removed {} temporary file(s) of interrupted writes from {}", n, dir_.string());
  }
  // The marker first: a run killed while it removes the earlier outputs leaves a folder that
  // says it is incomplete, never one without metrics.json and without the marker.
  io::write_file_atomic(
      dir_ / kIncompleteMarker,
      fmt::format("{} (pid {}) started writing this folder at {}. Until the run ends this file "
                  "stays: the folder is incomplete. The run removes it after its last output "
                  "(metrics.json).\n",
                  command, ::getpid(), utc_now()));
  for (const fs::path& p : e.outputs) {
    if (p.filename() == kIncompleteMarker) continue;
    fs::remove_all(p, ec);
    ensure<InputError>(!ec, "--overwrite: cannot remove '{}': {}", p.string(), ec.message());
  }
}

void OutputFolder::complete() {
  std::error_code ec;
  fs::remove(dir_ / kIncompleteMarker, ec);
  ensure(!ec, "cannot remove '{}': {}", (dir_ / kIncompleteMarker).string(), ec.message());
}

}  // namespace semfuse::pipeline
