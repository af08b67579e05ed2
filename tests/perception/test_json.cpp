// JsonWriter: escaping and structure of the documents the CLI writes.

#include <gtest/gtest.h>

#include "semfuse/core/error.hpp"
#include "semfuse/io/json.hpp"

namespace semfuse::io {
namespace {

TEST(JsonWriter, WritesTheDetectionDocumentShape) {
  JsonWriter w;
  w.begin_object();
  w.key("image").value("dir/a.png");
  w.key("width").value(1242);
  w.key("detections").begin_array();
  w.begin_object().key("score").value_fixed(0.93456, 2).key("box").begin_array();
  w.value_fixed(1.0, 2).value_fixed(2.5, 2).end_array().end_object();
  w.end_array().end_object();
  EXPECT_TRUE(w.complete());
  EXPECT_EQ(
      w.str(),
      R"({"image": "dir/a.png", "width": 1242, "detections": [{"score": 0.93, "box": [1, 2.5]}]})");
}

TEST(JsonWriter, EscapesQuotesBackslashesAndControlCharacters) {
  EXPECT_EQ(json_quote("a\"b\\c\nd\te\x01"), R"("a\"b\\c\nd\te\u0001")");
  EXPECT_EQ(json_quote("caf\xc3\xa9"), "\"caf\xc3\xa9\"");  // UTF-8 passes through
}

TEST(JsonWriter, FixedDecimalsTrimTrailingZerosAndNegativeZero) {
  JsonWriter w;
  w.begin_array().value_fixed(0.5, 3).value_fixed(-0.0001, 2).value_fixed(12.0, 2).end_array();
  EXPECT_EQ(w.str(), "[0.5, 0, 12]");
}

TEST(JsonWriter, NonFiniteNumbersBecomeNull) {
  JsonWriter w;
  w.begin_array().value(std::nan("")).value_fixed(1.0 / 0.0, 2).end_array();
  EXPECT_EQ(w.str(), "[null, null]");
}

TEST(JsonWriter, RejectsMisuse) {
  JsonWriter w;
  w.begin_object();
  EXPECT_THROW(w.value(1), Error);  // value without key
  EXPECT_THROW(w.end_array(), Error);
  JsonWriter v;
  v.begin_array();
  EXPECT_FALSE(v.complete());
}

}  // namespace
}  // namespace semfuse::io
