#include <filesystem>

#include "semfuse/eval/report.hpp"
#include "semfuse/io/atomic_file.hpp"
#include "semfuse/io/image_io.hpp"
#include "semfuse/pipeline/pipeline.hpp"

namespace semfuse::pipeline {
namespace fs = std::filesystem;

void write_report(const fs::path& dir, const RunSummary& s, const Taxonomy& taxonomy,
                  const std::string& title, const std::string& extra_md) {
  fs::create_directories(dir);
  io::write_png(dir / "timing.png", eval::render_timing_chart(s.report.timing.stages));
  const bool map_png = fs::exists(dir / "map_topdown.png");
  io::write_file_atomic(dir / "report.md",
                        s.report.to_markdown(taxonomy, title, extra_md, map_png));
  // Last: a folder with metrics.json has every other output of its run (docs/pipeline.md).
  io::write_file_atomic(dir / "metrics.json", s.metrics.dump(2));
}

}  // namespace semfuse::pipeline
