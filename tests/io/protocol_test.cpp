// skein serve's message reader and writer (io/protocol.h): an epoch written is read back to the
// same readings, and what is not a message is refused with the key that is wrong.
#include "skein/io/protocol.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>

#include "skein/core/error.h"

namespace skein {
namespace {

std::string protocol_refusal(const std::string& text) {
  try {
    parse_message(text, 2, 4);
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

TEST(Protocol, AnEpochWrittenReadsBackToItsReadings) {
  EpochMessage sent;
  sent.k = 7;
  sent.t_s = 0.7;
  sent.readings = {{1, 2, ReadingKind::range_m, 12.345678901234567, true, 0.12},
                   {0, 3, ReadingKind::range_m, std::numeric_limits<double>::quiet_NaN(), std::nullopt, std::nullopt},
                   {4, 2, ReadingKind::azimuth_rad, -1.25, false, std::nullopt}};
  sent.reading_rows = sent.readings.size();
  sent.user_motion = Vec::Constant(2, 0.25);
  sent.proximity.push_back({3, Vec::Constant(2, -1.5)});
  const Message back = parse_message(write_epoch_message(sent), 2, 4);
  ASSERT_EQ(back.type, MessageType::epoch);
  EXPECT_EQ(back.epoch.k, 7);
  EXPECT_EQ(back.epoch.t_s, 0.7);
  ASSERT_EQ(back.epoch.readings.size(), 3u);
  EXPECT_EQ(back.epoch.reading_rows, 3u);
  for (std::size_t r = 0; r < 3; ++r) {
    const Reading& a = back.epoch.readings[r];
    const Reading& b = sent.readings[r];
    EXPECT_EQ(a.i, b.i);
    EXPECT_EQ(a.j, b.j);
    EXPECT_EQ(a.kind, b.kind);
    EXPECT_TRUE(std::isnan(b.value) ? std::isnan(a.value) : a.value == b.value) << "reading " << r;  // bit for bit
    EXPECT_EQ(a.los, b.los);
    EXPECT_EQ(a.sigma, b.sigma);
  }
  ASSERT_TRUE(back.epoch.user_motion);
  EXPECT_EQ(*back.epoch.user_motion, *sent.user_motion);
  ASSERT_EQ(back.epoch.proximity.size(), 1u);
  EXPECT_EQ(back.epoch.proximity[0].id, 3);
  EXPECT_EQ(back.epoch.proximity[0].position, sent.proximity[0].position);
  EXPECT_TRUE(back.epoch.times.empty());
  // The readings' own times, bit for bit; a row without one (null) is at the epoch's t_s.
  sent.times = {0.61, 0.6499999999999999, 0.7};
  std::string text = write_epoch_message(sent);
  const Message timed = parse_message(text, 2, 4);
  EXPECT_EQ(timed.epoch.times, sent.times);
  const std::size_t last = text.rfind(",0.7]");
  ASSERT_NE(last, std::string::npos) << text;
  text.replace(last, 5, ",null]");
  EXPECT_EQ(parse_message(text, 2, 4).epoch.times, sent.times);
}

TEST(Protocol, WhatIsNotAMessageIsRefusedNamingTheKey) {
  const std::string epoch = R"({"skein":1,"type":"epoch","k":0,"t_s":0,"readings":[)";
  const std::pair<std::string, std::string> cases[] = {
      {R"({"skein":1,"type":"hello","type":"bye"})", "message: type: given twice"},
      {epoch + R"(],"pose":{"origin":[0,0],"axis_x":[1,0],"origin":[1,1]}})", "message k=0: pose.origin: given twice"},
      {R"({"skein":1,"type":"epoch","k":0,"t_s":1e999,"readings":[]})", "message: expected a JSON object (not valid JSON)"},
      {"\xff", "(not valid JSON)"},
      {epoch + R"([1,2,"range_m",3.0,null,0.1]]})", ""},
      {epoch + R"([1,2,"range_m",3.0,null,0.1,0,7]]})", "message k=0: readings[0]: expected a row [i, j, kind, value, los, sigma, t_s]"},
      {epoch + R"([1,2,"range_m",3.0,null,0.1,"now"]]})", "message k=0: readings[0].t_s: expected a number"},
      {epoch + R"([1,2,"range_m",3.0],[1,2,[3],3.0]]})", "message k=0: readings[1].kind: expected a kind name, got array"},
      {epoch + R"([1,2,"range_m",3.0,"often"]]})", R"(readings[0].los: expected true, false, "los", "nlos" or null, got "often")"},
      {epoch + R"([18446744073709551615,2,"range_m",3.0]]})", "readings[0].i: expected an integer in [-2147483647, 2147483647], got 18446744073709551615"},
      {epoch + R"(],"user_motion":[0.1,0.2,0.3]})", "message k=0: user_motion: expected an array of 2 numbers, got 3 entries"},
      {epoch + R"(],"proximity":[[1,0.5]]})", "message k=0: proximity[0]: expected a row [id, x, y], got 2 entries"},
  };
  for (const auto& [text, expected] : cases) {
    const std::string e = protocol_refusal(text);
    if (expected.empty()) {
      EXPECT_EQ(e, "") << text;
    } else {
      EXPECT_NE(e.find(expected), std::string::npos) << text << "\n got: " << e;
    }
  }
}

}  // namespace
}  // namespace skein
