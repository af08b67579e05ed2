#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "semfuse/core/error.hpp"
#include "semfuse/io/ply.hpp"
#include "semfuse/io/taxonomy_yaml.hpp"

namespace semfuse::io {
namespace {

namespace fs = std::filesystem;

TEST(Ply, SemanticCloudRoundTrip) {
  const Taxonomy t = default_taxonomy();
  SemanticCloud cloud;
  cloud.probabilities.assign(3, t.size(), 0.f);
  for (int i = 0; i < 3; ++i) {
    cloud.points.push_back(1.f * i, -2.f * i, 0.5f, 10.f * i);
    cloud.probabilities(i, 2 * i) = 0.7f;
    cloud.probabilities(i, 14) += 0.3f;
  }
  cloud.update_labels();
  cloud.sources = {1, 2, 3};
  const fs::path p =
      fs::temp_directory_path() / ("semfuse_ply_" + std::to_string(::getpid()) + ".ply");
  write_semantic_ply(p, cloud, t,
                     {.with_probabilities = true, .with_sources = true, .with_intensity = true});
  const PlyData ply = read_ply(p);
  ASSERT_EQ(ply.vertex_count, 3u);
  EXPECT_EQ(ply.column("x")[2], 2.0);
  EXPECT_EQ(ply.column("label")[1], 2.0);
  EXPECT_EQ(ply.column("red")[1], t[2].color.r);
  EXPECT_FLOAT_EQ(static_cast<float>(ply.column("confidence")[0]), 0.7f);
  EXPECT_FLOAT_EQ(static_cast<float>(ply.column("prob_unlabeled")[2]), 0.3f);
  EXPECT_EQ(ply.column("sources")[2], 3.0);
  EXPECT_EQ(ply.column("intensity")[1], 10.0);
  EXPECT_NE(std::find(ply.comments.begin(), ply.comments.end(), "class 6 person"),
            ply.comments.end());
  const LabelledPoints lp = read_labelled_ply(p);
  ASSERT_EQ(lp.points.size(), 3u);
  EXPECT_EQ(lp.labels, cloud.labels);
  EXPECT_EQ(lp.points.y[2], -4.f);
  fs::remove(p);
}

TEST(Ply, LabelledReadNamesTheMissingProperty) {
  const fs::path p =
      fs::temp_directory_path() / ("semfuse_ply_nolabel_" + std::to_string(::getpid()) + ".ply");
  {
    std::ofstream out(p);
    out << "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\n"
           "property float z\nend_header\n1 2 3\n";
  }
  try {
    (void)read_labelled_ply(p);
    ADD_FAILURE() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("'label'"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find(p.string()), std::string::npos) << e.what();
  }
  fs::remove(p);
}

TEST(Ply, TruncatedFileIsReported) {
  const Taxonomy t = default_taxonomy();
  SemanticCloud cloud;
  cloud.points.push_back(1, 2, 3);
  cloud.points.push_back(4, 5, 6);
  cloud.labels = {0, 1};
  const fs::path p =
      fs::temp_directory_path() / ("semfuse_ply_t_" + std::to_string(::getpid()) + ".ply");
  write_semantic_ply(p, cloud, t);
  fs::resize_file(p, fs::file_size(p) - 5);
  try {
    (void)read_ply(p);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("truncated"), std::string::npos) << e.what();
  }
  fs::remove(p);
}

}  // namespace
}  // namespace semfuse::io
