// Tests Channel and Schema (schema.cpp): validation messages, the forklift's schema,
// and the JSON form of recording.json, including hostile and malformed input.
#include "mlr/schema.h"

#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <typeinfo>
#include <utility>
#include <vector>

#include "test_data.h"

namespace mlr {
namespace {

using testing::throws_with;

// a schema's JSON with one channel object in place of CHANNEL
std::string with_channel(const std::string& channel) { return R"({"channels":[)" + channel + "]}"; }

// names, dtypes and shapes that are allowed, with the sizes they give
TEST(Schema, ChannelsThatAreValid) {
  const Channel scalar = Channel::numeric("speed", {});
  EXPECT_EQ(scalar.size(), 1);
  EXPECT_EQ(scalar.dtype, "float32");
  EXPECT_EQ(scalar.item_bytes(), 4);
  EXPECT_FALSE(scalar.is_image());
  const Channel grid = Channel::numeric("a.b-c_D9", {2, 3, 4}, "int64", "m", {});
  EXPECT_EQ(grid.size(), 24);
  EXPECT_EQ(grid.item_bytes(), 8);
  EXPECT_EQ(grid.unit, "m");
  EXPECT_EQ(Channel::numeric(std::string(64, 'n'), {1}).name, std::string(64, 'n'));
  EXPECT_EQ(Channel::numeric("big", {int64_t{1} << 24}, "uint8").size(), int64_t{1} << 24);
  EXPECT_EQ(Channel::numeric("square", {4096, 4096}, "uint8").size(), int64_t{1} << 24);
  const std::pair<const char*, int> bytes[] = {
      {"uint8", 1}, {"int32", 4}, {"int64", 8}, {"float32", 4}, {"float64", 8}};
  for (const auto& [dtype, n] : bytes) {
    EXPECT_EQ(Channel::numeric("x", {2}, dtype).item_bytes(), n) << dtype;
  }
  const Channel labelled = Channel::numeric("pose", {3}, "float64", "m, m, rad", {"x", "y", "yaw"});
  EXPECT_EQ(labelled.labels, (std::vector<std::string>{"x", "y", "yaw"}));

  const Channel camera = Channel::image("camera", 48, 64);
  EXPECT_TRUE(camera.is_image());
  EXPECT_EQ(camera.dtype, "uint8");
  EXPECT_EQ(camera.shape, (std::vector<int64_t>{48, 64, 3}));
  EXPECT_EQ(camera.size(), 48 * 64 * 3);
  EXPECT_EQ(camera.item_bytes(), 1);
  EXPECT_EQ(Channel::image("depth", 1, 1, 1).shape, (std::vector<int64_t>{1, 1, 1}));
  EXPECT_EQ(Channel::image("wide", 1, 32768, 1).shape, (std::vector<int64_t>{1, 32768, 1}));
}

// every bad name, dtype, shape and channel count is an invalid_argument naming it
TEST(Schema, ChannelValidationMessages) {
  for (const std::string& name : {std::string(), std::string(65, 'n'), std::string("a b"), std::string("a/b"),
                                  std::string("caf\xC3\xA9"), std::string("x\n"), std::string("a:b")}) {
    EXPECT_TRUE(throws_with<std::invalid_argument>([&] { Channel::numeric(name, {1}); },
                                                   "a channel name has 1 to 64 letters"))
        << "'" << name << "'";
    EXPECT_TRUE(
        throws_with<std::invalid_argument>([&] { Channel::image(name, 4, 4); }, "got '" + name + "'"));
  }
  for (const char* dtype : {"", "float16", "int8", "uint16", "Float32", "float32 ", "double"}) {
    EXPECT_TRUE(throws_with<std::invalid_argument>(
        [&] { Channel::numeric("x", {1}, dtype); },
        "channel 'x': expected dtype uint8, int32, int64, float32 or float64, got '" + std::string(dtype) +
            "'"))
        << dtype;
  }
  EXPECT_TRUE(throws_with<std::invalid_argument>([] { Channel::numeric("x", {0}); },
                                                 "channel 'x': expected sizes in [1, 2^24], got 0"));
  EXPECT_TRUE(throws_with<std::invalid_argument>([] { Channel::numeric("x", {3, -1}); }, "got -1"));
  EXPECT_TRUE(throws_with<std::invalid_argument>([] { Channel::numeric("x", {(int64_t{1} << 24) + 1}); },
                                                 "got 16777217"));
  EXPECT_TRUE(
      throws_with<std::invalid_argument>([] { Channel::numeric("x", {int64_t{1} << 62}); }, "[1, 2^24]"));
  EXPECT_TRUE(throws_with<std::invalid_argument>([] { Channel::numeric("x", {4096, 4097}); },
                                                 "more than 2^24 values a sample"));
  // sizes that would overflow a 64-bit product are refused before they are multiplied
  EXPECT_TRUE(throws_with<std::invalid_argument>(
      [] { Channel::numeric("x", {1 << 24, 1 << 24, 1 << 24, 1 << 24}); }, "more than 2^24 values"));
  EXPECT_TRUE(
      throws_with<std::invalid_argument>([] { Channel::numeric("x", {3}, "float32", "", {"a", "b"}); },
                                         "channel 'x': expected 3 labels, got 2"));
  EXPECT_TRUE(throws_with<std::invalid_argument>([] { Channel::numeric("x", {}, "float32", "", {"a", "b"}); },
                                                 "expected 1 labels, got 2"));

  EXPECT_TRUE(throws_with<std::invalid_argument>(
      [] { Channel::image("cam", 0, 4); }, "image channel 'cam': expected a size in [1, 32768], got 0 x 4"));
  EXPECT_TRUE(throws_with<std::invalid_argument>([] { Channel::image("cam", 4, -2); }, "got 4 x -2"));
  EXPECT_TRUE(throws_with<std::invalid_argument>([] { Channel::image("cam", 32769, 4); }, "got 32769 x 4"));
  EXPECT_TRUE(throws_with<std::invalid_argument>([] { Channel::image("cam", 4, 32769); }, "got 4 x 32769"));
  for (int channels : {0, 2, 4, -1}) {
    EXPECT_TRUE(throws_with<std::invalid_argument>(
        [&] { Channel::image("cam", 4, 4, channels); },
        "image channel 'cam': expected 1 or 3 colour channels, got " + std::to_string(channels)));
  }
}

// a schema has channels, each name once; channel() names the ones there are
TEST(Schema, ChannelsAndDuplicates) {
  EXPECT_TRUE(throws_with<std::invalid_argument>([] { Schema(std::vector<Channel>{}); },
                                                 "expected at least one channel"));
  EXPECT_TRUE(throws_with<std::invalid_argument>(
      [] {
        Schema({Channel::numeric("a", {1}), Channel::image("b", 2, 2), Channel::numeric("a", {3}, "int32")});
      },
      "channel 'a' appears twice"));
  EXPECT_TRUE(throws_with<std::invalid_argument>(
      [] { Schema({Channel::image("cam", 2, 2), Channel::image("cam", 2, 2)}); }, "'cam' appears twice"));

  const Schema s(
      {Channel::numeric("a", {1}), Channel::image("b", 2, 2), Channel::numeric("c", {2}, "int32")});
  ASSERT_EQ(s.channels().size(), 3u);
  EXPECT_EQ(s.find("a"), 0);
  EXPECT_EQ(s.find("b"), 1);
  EXPECT_EQ(s.find("c"), 2);
  EXPECT_EQ(s.find("A"), -1);
  EXPECT_EQ(s.find(""), -1);
  EXPECT_EQ(&s.channel("c"), &s.channels()[2]);
  EXPECT_TRUE(throws_with<std::invalid_argument>([&] { (void)s.channel("d"); },
                                                 "unknown channel 'd': the recording has a, b, c"));
  // order matters for equality: it is the order of a record's fields
  EXPECT_NE(s, Schema({Channel::image("b", 2, 2), Channel::numeric("a", {1}),
                       Channel::numeric("c", {2}, "int32")}));
  EXPECT_EQ(Schema().channels().size(), 0u);
}

// a record's size is bounded, whatever the channels: 32 channels of 2^24 float64 would
// sum to 2^32 + 28 bytes, which an int of the journal's would wrap to 28
TEST(Schema, ASamplesSizeAndChannelCountAreBounded) {
  std::vector<Channel> big;
  for (int i = 0; i < 32; ++i) big.push_back(Channel::numeric("c" + std::to_string(i), {1 << 24}, "float64"));
  EXPECT_TRUE(throws_with<std::invalid_argument>([&] { Schema{big}; },
                                                 "hold 4294967296 bytes a sample together, more than 2^28"));
  big.resize(2);  // 2 x 128 MiB: exactly the bound
  EXPECT_EQ(Schema(big).numeric_bytes(), Schema::kMaxSampleBytes);
  std::vector<Channel> many;
  for (size_t i = 0; i <= Schema::kMaxChannels; ++i) many.push_back(Channel::numeric("c" + std::to_string(i), {1}));
  EXPECT_TRUE(throws_with<std::invalid_argument>([&] { Schema{many}; }, "at most 256 channels, got 257"));
  // and from a recording.json alike: the bound is the constructor's
  nlohmann::json j = nlohmann::json::parse(Schema({Channel::numeric("a", {1})}).to_json());
  nlohmann::json one = j["channels"][0];
  j["channels"] = nlohmann::json::array();
  for (int i = 0; i < 32; ++i) {
    one["name"] = "c" + std::to_string(i);
    one["shape"] = {1 << 24};
    one["dtype"] = "float64";
    j["channels"].push_back(one);
  }
  EXPECT_TRUE(throws_with<std::invalid_argument>([&] { (void)Schema::from_json(j.dump()); }, "more than 2^28"));
}

// the forklift of the paper: camera, 8 infra-red distances, pose and action (the command)
TEST(Schema, Forklift) {
  const Schema s = Schema::forklift(48, 64);
  ASSERT_EQ(s.channels().size(), 4u);
  const Channel& camera = s.channels()[0];
  EXPECT_EQ(camera.name, "camera");
  EXPECT_TRUE(camera.is_image());
  EXPECT_EQ(camera.shape, (std::vector<int64_t>{48, 64, 3}));

  const Channel& ir = s.channels()[1];
  EXPECT_EQ(ir.name, "ir");
  EXPECT_FALSE(ir.is_image());
  EXPECT_EQ(ir.shape, (std::vector<int64_t>{8}));
  EXPECT_EQ(ir.dtype, "float32");
  EXPECT_EQ(ir.unit, "m");
  EXPECT_EQ(ir.labels, (std::vector<std::string>{"front", "l", "ll", "lll", "rear", "rrr", "rr", "r"}));

  const Channel& pose = s.channels()[2];
  EXPECT_EQ(pose.name, "pose");
  EXPECT_EQ(pose.shape, (std::vector<int64_t>{3}));
  EXPECT_EQ(pose.unit, "m, m, rad");
  EXPECT_EQ(pose.labels, (std::vector<std::string>{"x", "y", "yaw"}));

  const Channel& command = s.channels()[3];
  EXPECT_EQ(command.name, "action");
  EXPECT_EQ(command.shape, (std::vector<int64_t>{3}));
  EXPECT_EQ(command.unit, "m/s, rad/s, m");
  EXPECT_EQ(command.labels, (std::vector<std::string>{"velocity", "angular_velocity", "fork_position"}));

  const Schema d = Schema::forklift(2, 3, "float64");
  for (int c = 1; c < 4; ++c) EXPECT_EQ(d.channels()[c].dtype, "float64");
  EXPECT_EQ(d.channels()[0].shape, (std::vector<int64_t>{2, 3, 3}));
  EXPECT_TRUE(throws_with<std::invalid_argument>([] { Schema::forklift(0, 64); }, "got 0 x 64"));
  EXPECT_TRUE(throws_with<std::invalid_argument>([] { Schema::forklift(4, 4, "half"); }, "got 'half'"));
}

// from_json(to_json(s)) == s for every kind of channel, and to_json is stable
TEST(Schema, JsonRoundTrip) {
  const Schema schemas[] = {
      Schema::forklift(480, 640),
      Schema::forklift(1, 1, "float64"),
      Schema({Channel::numeric("scalar", {}, "uint8"), Channel::numeric("grid", {2, 3, 4}, "int32", "counts"),
              Channel::numeric("big", {1 << 20}, "int64"),
              Channel::numeric("f64", {2}, "float64", "", {"a", "b"}), Channel::image("gray", 7, 9, 1),
              Channel::image("rgb", 32768, 1, 3),
              Channel::numeric("unicode_unit", {1}, "float32", "\xC2\xB5m \"quoted\" \\ back")}),
  };
  for (const Schema& s : schemas) {
    const std::string json = s.to_json();
    SCOPED_TRACE(json.substr(0, 200));
    EXPECT_EQ(json.find('\n'), std::string::npos);
    const Schema back = Schema::from_json(json);
    EXPECT_EQ(back, s);
    EXPECT_EQ(back.to_json(), json);
  }
  // what a hand-written recording.json holds: keys in any order, unit and labels optional
  const Schema hand =
      Schema::from_json(R"({"channels":[{"shape":[2],"name":"v","dtype":"float64","kind":"numeric"},)"
                        R"({"kind":"image","name":"cam","dtype":"uint8","shape":[3,4,1]}]})");
  EXPECT_EQ(hand, Schema({Channel::numeric("v", {2}, "float64"), Channel::image("cam", 3, 4, 1)}));
}

// anything that is not a valid schema is an invalid_argument, never a crash
TEST(Schema, BadJsonIsInvalidArgument) {
  const std::string numeric_ok = R"({"name":"v","kind":"numeric","dtype":"float32","shape":[2]})";
  const std::string image_ok = R"({"name":"cam","kind":"image","dtype":"uint8","shape":[4,4,3]})";
  ASSERT_NO_THROW(Schema::from_json(with_channel(numeric_ok)));
  ASSERT_NO_THROW(Schema::from_json(with_channel(image_ok)));
  const std::pair<std::string, std::string> cases[] = {
      // not JSON, or not an object with channels
      {"", "not valid JSON"},
      {"{", "not valid JSON"},
      {"{\"channels\":[]", "not valid JSON"},
      {"\xFF\xFE", "not valid JSON"},
      {"null", "not a schema"},
      {"42", "not a schema"},
      {"[]", "not a schema"},
      {"{}", "not a schema"},
      {R"({"channels":null})", "Schema:"},
      {R"({"channels":5})", "not a schema"},
      {R"({"channels":"abc"})", "not a schema"},
      {R"({"channels":[]})", "expected at least one channel"},
      {R"({"channels":[5]})", "not a schema"},
      {R"({"channels":[null]})", "not a schema"},
      // missing keys
      {with_channel(R"({"kind":"numeric","dtype":"float32","shape":[2]})"), "not a schema"},
      {with_channel(R"({"name":"v","dtype":"float32","shape":[2]})"), "not a schema"},
      {with_channel(R"({"name":"v","kind":"numeric","shape":[2]})"), "not a schema"},
      {with_channel(R"({"name":"v","kind":"numeric","dtype":"float32"})"), "not a schema"},
      {with_channel(R"({"name":"cam","kind":"image","shape":[4,4,3]})"), "not a schema"},
      // wrong types
      {with_channel(R"({"name":5,"kind":"numeric","dtype":"float32","shape":[2]})"), "not a schema"},
      {with_channel(R"({"name":"v","kind":1,"dtype":"float32","shape":[2]})"), "not a schema"},
      {with_channel(R"({"name":"v","kind":"numeric","dtype":32,"shape":[2]})"), "not a schema"},
      {with_channel(R"({"name":"v","kind":"numeric","dtype":"float32","shape":2})"), "not a schema"},
      {with_channel(R"({"name":"v","kind":"numeric","dtype":"float32","shape":["2"]})"), "not a schema"},
      {with_channel(R"({"name":"v","kind":"numeric","dtype":"float32","shape":[[2]]})"), "not a schema"},
      {with_channel(R"({"name":"v","kind":"numeric","dtype":"float32","shape":[2],"unit":7})"),
       "not a schema"},
      {with_channel(R"({"name":"v","kind":"numeric","dtype":"float32","shape":[2],"labels":"ab"})"),
       "not a schema"},
      {with_channel(R"({"name":"v","kind":"numeric","dtype":"float32","shape":[2],"labels":[1,2]})"),
       "not a schema"},
      // bad values
      {with_channel(R"({"name":"v","kind":"vector","dtype":"float32","shape":[2]})"),
       "unknown channel kind 'vector'"},
      {with_channel(R"({"name":"v w","kind":"numeric","dtype":"float32","shape":[2]})"), "got 'v w'"},
      {with_channel(R"({"name":"v","kind":"numeric","dtype":"float16","shape":[2]})"), "got 'float16'"},
      {with_channel(R"({"name":"v","kind":"numeric","dtype":"float32","shape":[0]})"), "got 0"},
      {with_channel(R"({"name":"v","kind":"numeric","dtype":"float32","shape":[-5]})"), "got -5"},
      {with_channel(R"({"name":"v","kind":"numeric","dtype":"float32","shape":[2],"labels":["a"]})"),
       "expected 2 labels, got 1"},
      {with_channel(R"({"name":"cam","kind":"image","dtype":"float32","shape":[4,4,3]})"), "uint8 (h, w, c)"},
      {with_channel(R"({"name":"cam","kind":"image","dtype":"uint8","shape":[4,4]})"), "uint8 (h, w, c)"},
      {with_channel(R"({"name":"cam","kind":"image","dtype":"uint8","shape":[4,4,3,1]})"), "uint8 (h, w, c)"},
      {with_channel(R"({"name":"cam","kind":"image","dtype":"uint8","shape":[4,4,2]})"), "got 2"},
      {with_channel(R"({"name":"cam","kind":"image","dtype":"uint8","shape":[0,4,3]})"), "got 0 x 4"},
      {with_channel(numeric_ok + "," + numeric_ok), "channel 'v' appears twice"},
      // huge shapes
      {with_channel(R"({"name":"v","kind":"numeric","dtype":"float32","shape":[16777217]})"), "got 16777217"},
      {with_channel(R"({"name":"v","kind":"numeric","dtype":"float32","shape":[9223372036854775807]})"),
       "[1, 2^24]"},
      {with_channel(R"({"name":"v","kind":"numeric","dtype":"float32","shape":[18446744073709551615]})"),
       "Schema"},
      {with_channel(R"({"name":"v","kind":"numeric","dtype":"float32","shape":[65536,65536,65536]})"),
       "more than 2^24"},
      {with_channel(R"({"name":"cam","kind":"image","dtype":"uint8","shape":[40000,4,3]})"), "got 40000 x 4"},
      {with_channel(R"({"name":"cam","kind":"image","dtype":"uint8","shape":[4,4,1000000]})"),
       "1 or 3 colour channels"},
      // deep nesting and huge texts are refused before they are parsed
      {std::string(100000, '[') + std::string(100000, ']'), "nests deeper than 8"},
      {with_channel(R"({"name":"v","kind":"numeric","dtype":"float32","shape":[2],"unit":[[[[[[[]]]]]]]})"),
       "nests deeper than 8"},
      {with_channel(numeric_ok) + std::string((1 << 20) + 1, ' '), "expected at most 1048576"},
  };
  for (const auto& c : cases) {
    const std::string& json = c.first;  // not a structured binding: the lambda captures it (clang < 16)
    EXPECT_TRUE(throws_with<std::invalid_argument>([&] { Schema::from_json(json); }, c.second))
        << json.substr(0, 200);
  }
}

// shape values are integers: a float, a boolean or a value beyond int must not be
// read as some other, valid, size
TEST(Schema, BadShapeValuesAreNotConverted) {
  const std::string cases[] = {
      with_channel(R"({"name":"v","kind":"numeric","dtype":"float32","shape":[2.5]})"),
      with_channel(R"({"name":"v","kind":"numeric","dtype":"float32","shape":[true,3]})"),
      with_channel(R"({"name":"v","kind":"numeric","dtype":"float32","shape":[1e300]})"),
      with_channel(R"({"name":"cam","kind":"image","dtype":"uint8","shape":[4.9,4,3]})"),
      // 2^32 + 1 and 2^32 + 2: as int they would be 1 and 2, a valid image
      with_channel(R"({"name":"cam","kind":"image","dtype":"uint8","shape":[4294967297,4294967298,3]})"),
      with_channel(R"({"name":"cam","kind":"image","dtype":"uint8","shape":[4,4,4294967299]})"),
  };
  for (const std::string& json : cases) {
    std::string accepted;
    try {
      accepted = Schema::from_json(json).to_json();
    } catch (const std::invalid_argument&) {
      continue;
    } catch (const std::exception& e) {
      ADD_FAILURE() << json << ": threw " << typeid(e).name() << " (" << e.what()
                    << "), expected invalid_argument";
      continue;
    }
    ADD_FAILURE() << json << " was accepted as " << accepted;
  }
}

// a unit or label that is not UTF-8 is refused when the channel is made, or survives
// the JSON round trip; it must not make to_json() throw something else later (when a
// recording's metadata is already half written)
TEST(Schema, UnitAndLabelsThatAreNotUtf8) {
  const std::pair<std::string, std::vector<std::string>> cases[] = {{"\xFF", {}}, {"m", {"ok", "\xC3"}}};
  for (const auto& [unit, labels] : cases) {
    Channel c;
    try {
      c = Channel::numeric("x", {static_cast<int64_t>(std::max<size_t>(labels.size(), 1))}, "float32", unit,
                           labels);
    } catch (const std::invalid_argument&) {
      continue;
    }
    const Schema s({c});
    std::string json;
    ASSERT_EQ(testing::outcome_of([&] { json = s.to_json(); }), testing::Outcome::kAccepted)
        << "Channel::numeric accepted a unit or label that Schema::to_json cannot write";
    EXPECT_EQ(Schema::from_json(json), s);
  }
}

}  // namespace
}  // namespace mlr
