// docs/sequence-format.md is the spec a converter is written from: these tests read a scan file
// written by the library with nothing but the document's table and checksum pseudo-code.

#include <gtest/gtest.h>

#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>

#include "semfuse/core/error.hpp"
#include "semfuse/io/sequence.hpp"

namespace semfuse::io {
namespace {
namespace fs = std::filesystem;

/// The checksum exactly as docs/sequence-format.md writes it (not the library's function).
std::uint64_t doc_checksum(const std::string& d) {
  const auto rotl = [](std::uint64_t h) { return (h << 29) | (h >> 35); };
  std::uint64_t h = 0x243f6a8885a308d3ULL ^ static_cast<std::uint64_t>(d.size());
  const std::size_t full = d.size() / 8 * 8;
  for (std::size_t i = 0; i < full; i += 8) {
    std::uint64_t w = 0;
    for (int b = 7; b >= 0; --b) w = (w << 8) | static_cast<unsigned char>(d[i + b]);
    h = (rotl(h) ^ w) * 0x9e3779b97f4a7c15ULL;
  }
  std::uint64_t tail = 0;
  for (std::size_t b = d.size(); b > full; --b)
    tail = (tail << 8) | static_cast<unsigned char>(d[b - 1]);
  h = (rotl(h) ^ tail) * 0x9e3779b97f4a7c15ULL;
  return h ^ (h >> 32);
}

template <typename T>
T at(const std::string& d, std::size_t offset) {
  T v;
  std::memcpy(&v, d.data() + offset, sizeof(T));
  return v;
}

data::LidarScan three_points() {
  data::LidarScan s;
  s.cloud.push_back(1.5f, -2.f, 0.25f, 0.5f, 1000, 3, 7);
  s.cloud.push_back(4.f, 5.f, 6.f, 1.f, 2000, 0, 8);
  s.cloud.push_back(-1.f, 0.f, 9.f, 0.f, 3000, 31, 1023);
  s.cloud.stamp = 123456789012345;
  s.gt_labels = {2, 8, 14};
  return s;
}

std::string write_and_read(const data::LidarScan& s, const std::string& name) {
  const fs::path p = fs::temp_directory_path() / name;
  write_scan_file(p, s);
  std::ifstream in(p, std::ios::binary);
  std::string d((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  fs::remove(p);
  return d;
}

TEST(SequenceDoc, ScanByteLayoutIsTheDocumentsTable) {
  const data::LidarScan s = three_points();
  const std::string d = write_and_read(s, "semfuse_doc_scan.scan");
  const std::size_t n = 3;
  ASSERT_EQ(d.size(), 32 + n * 25 + 8);
  EXPECT_EQ(d.substr(0, 8), "SFSCAN01");
  EXPECT_EQ(at<std::uint32_t>(d, 8), 1u);
  EXPECT_EQ(at<std::uint32_t>(d, 12), 1u);  // labels present
  EXPECT_EQ(at<std::uint64_t>(d, 16), n);
  EXPECT_EQ(at<std::int64_t>(d, 24), s.cloud.stamp);
  for (std::size_t i = 0; i < n; ++i) {
    EXPECT_EQ(at<float>(d, 32 + 4 * i), s.cloud.x[i]);
    EXPECT_EQ(at<float>(d, 32 + 4 * n + 4 * i), s.cloud.y[i]);
    EXPECT_EQ(at<float>(d, 32 + 8 * n + 4 * i), s.cloud.z[i]);
    EXPECT_EQ(at<float>(d, 32 + 12 * n + 4 * i), s.cloud.intensity[i]);
    EXPECT_EQ(at<std::int32_t>(d, 32 + 16 * n + 4 * i), s.cloud.time_offset_ns[i]);
    EXPECT_EQ(at<std::uint16_t>(d, 32 + 20 * n + 2 * i), s.cloud.ring[i]);
    EXPECT_EQ(at<std::uint16_t>(d, 32 + 22 * n + 2 * i), s.cloud.column[i]);
    EXPECT_EQ(at<std::uint8_t>(d, 32 + 24 * n + i), s.gt_labels[i]);
  }
}

TEST(SequenceDoc, ChecksumIsTheDocumentsAlgorithm) {
  for (const bool labels : {true, false}) {
    data::LidarScan s = three_points();
    if (!labels) s.gt_labels.clear();  // 32 + 72 bytes: a tail of 0 bytes; with labels 3
    const std::string d = write_and_read(s, "semfuse_doc_checksum.scan");
    EXPECT_EQ(at<std::uint64_t>(d, d.size() - 8), doc_checksum(d.substr(0, d.size() - 8)))
        << "labels " << labels;
  }
}

TEST(SequenceDoc, AFileWrittenFromTheDocumentReadsBack) {
  // A converter's output, built from the table alone (no labels: flag 0).
  std::string d = "SFSCAN01";
  const auto put = [&d](const auto& v) { d.append(reinterpret_cast<const char*>(&v), sizeof(v)); };
  put(std::uint32_t{1});
  put(std::uint32_t{0});
  put(std::uint64_t{2});
  put(std::int64_t{5'000'000});
  for (float v : {1.f, 2.f, 3.f, 4.f, 5.f, 6.f, 0.25f, 0.75f}) put(v);  // x, y, z, intensity
  for (std::int32_t v : {0, 40'000}) put(v);
  for (std::uint16_t v : {1, 2, 10, 11}) put(v);  // rings, columns
  put(doc_checksum(d));
  const fs::path p = fs::temp_directory_path() / "semfuse_doc_converter.scan";
  std::ofstream(p, std::ios::binary) << d;
  const data::LidarScan s = read_scan_file(p);
  fs::remove(p);
  ASSERT_EQ(s.cloud.size(), 2u);
  EXPECT_EQ(s.cloud.stamp, 5'000'000);
  EXPECT_EQ(s.cloud.y[1], 4.f);
  EXPECT_EQ(s.cloud.intensity[1], 0.75f);
  EXPECT_EQ(s.cloud.time_offset_ns[1], 40'000);
  EXPECT_EQ(s.cloud.column[1], 11);
  EXPECT_TRUE(s.gt_labels.empty());
}

}  // namespace
}  // namespace semfuse::io
