// Json: the writer behind metrics.json, bench.json and `semfuse detect --json`.

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "semfuse/io/json_writer.hpp"

namespace semfuse::io {
namespace {

TEST(Json, WritesTheDetectionDocumentShapeInInsertionOrder) {
  Json doc = Json::object();
  doc["image"] = "dir/a.png";
  doc["width"] = 1242;
  Json det = Json::object();
  det["score"] = 0.93;
  Json box = Json::array();
  box.push_back(1.0);
  box.push_back(2.5);
  det["box"] = std::move(box);
  Json list = Json::array();
  list.push_back(std::move(det));
  doc["detections"] = std::move(list);
  EXPECT_EQ(doc.dump(-1),
            R"({"image":"dir/a.png","width":1242,"detections":[{"score":0.93,"box":[1,2.5]}]})");
}

TEST(Json, EscapesQuotesBackslashesAndControlCharacters) {
  EXPECT_EQ(json_escape("a\"b\\c\nd\te\x01"), R"(a\"b\\c\nd\te\u0001)");
  EXPECT_EQ(json_escape("caf\xc3\xa9"), "caf\xc3\xa9");  // UTF-8 passes through
}

TEST(Json, NonFiniteNumbersBecomeNull) {
  Json a = Json::array();
  a.push_back(std::nan(""));
  a.push_back(std::numeric_limits<double>::infinity());
  EXPECT_EQ(a.dump(-1), "[null,null]");
}

}  // namespace
}  // namespace semfuse::io
