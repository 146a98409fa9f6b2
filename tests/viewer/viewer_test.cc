// The Foxglove viewer: the client-message parser and frames (unit), and `omni view` / `omni live
// --view` against the reference client from npm (@foxglove/ws-protocol over ws, payloads decoded
// by @foxglove/rosmsg2-serialization and compared byte for byte with the log read by @mcap/core).
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cstdlib>
#include <fstream>
#include <nlohmann/json.hpp>

#include "omni/formats/log.h"
#include "omni/formats/topics.h"
#include "omni/viewer/protocol.h"
#include "test_data.h"

namespace omni::viewer {
namespace {

TEST(ViewerProtocol, ParsesSubscribeAndRefusesWhatItDoesNotOffer) {
  auto m = ParseClientText(R"({"op":"subscribe","subscriptions":[{"id":1,"channelId":3},{"id":2.0,"channelId":4}]})");
  ASSERT_TRUE(m.ok()) << m.status().ToString();
  EXPECT_EQ(m->kind, ClientMessage::Kind::kSubscribe);
  ASSERT_EQ(m->subscriptions.size(), 2u);
  EXPECT_EQ(m->subscriptions[1], std::make_pair(2u, 4u));
  auto set = ParseClientText(R"({"op":"setParameters","parameters":[{"name":"playback.rate","value":2}],"id":"r1"})");
  ASSERT_TRUE(set.ok());
  EXPECT_EQ(set->parameters[0].number, 2.0);
  EXPECT_EQ(*set->request_id, "r1");
  auto adv = ParseClientText(R"({"op":"advertise","channels":[]})");
  ASSERT_TRUE(adv.ok());
  EXPECT_EQ(adv->kind, ClientMessage::Kind::kRefused);  // No clientPublish.
  auto pub = ParseClientBinary(std::string("\x01\x00\x00\x00\x00xyz", 8));
  ASSERT_TRUE(pub.ok());
  EXPECT_EQ(pub->kind, ClientMessage::Kind::kRefused);
  for (const char* bad : {"", "null", "{}", R"({"op":"subscribe","subscriptions":[{"id":4294967296,"channelId":1}]})",
                          R"({"op":"subscribe","subscriptions":[{"id":1.5,"channelId":1}]})", R"({"op":"unsubscribe","subscriptionIds":"x"})",
                          R"({"op":"setParameters","parameters":[{"name":"a","value":[1]}]})"}) {
    EXPECT_FALSE(ParseClientText(bad).ok()) << bad;
  }
  EXPECT_FALSE(ParseClientText(std::string(100, '[')).ok());
  EXPECT_FALSE(ParseClientBinary(std::string("\x02\x01\x00\x00\x00\x02\x00\x00\x00\xff\xff\xff\xff", 13)).ok());
  EXPECT_FALSE(ParseClientBinary("\x09").ok());
}

TEST(ViewerProtocol, FramesAreLittleEndianAsTheSpecLaysThemOut) {
  const std::string f = MessageDataFrame(0x01020304, 0x1122334455667788ULL, "ab");
  ASSERT_EQ(f.size(), 15u);
  EXPECT_EQ(f[0], 0x01);
  EXPECT_EQ(f.substr(1, 4), std::string("\x04\x03\x02\x01", 4));
  EXPECT_EQ(f.substr(5, 8), std::string("\x88\x77\x66\x55\x44\x33\x22\x11", 8));
  EXPECT_EQ(f.substr(13), "ab");
  EXPECT_EQ(TimeFrame(1), std::string("\x02\x01\x00\x00\x00\x00\x00\x00\x00", 9));
  EXPECT_EQ(ChooseSubprotocol({"x", "foxglove.sdk.v1"}), "foxglove.sdk.v1");
  EXPECT_EQ(ChooseSubprotocol({"foxglove.websocket.v1", "foxglove.sdk.v1"}), "foxglove.websocket.v1");
  EXPECT_EQ(ChooseSubprotocol({"json"}), "");
  EXPECT_EQ(ParseViewAddress("8765")->first, "127.0.0.1");
  EXPECT_EQ(ParseViewAddress("0.0.0.0:9000")->second, 9000);
  EXPECT_FALSE(ParseViewAddress("70000").ok());
  EXPECT_FALSE(ParseViewAddress(":80").ok());
}

bool Required() {
  const char* v = std::getenv("OMNI_REQUIRE_INTEROP");
  return v != nullptr && std::string(v) == "1";
}

// A port that was free a moment ago.
int FreePort() {
  const int s = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  a.sin_port = 0;
  bind(s, reinterpret_cast<sockaddr*>(&a), sizeof(a));
  socklen_t n = sizeof(a);
  getsockname(s, reinterpret_cast<sockaddr*>(&a), &n);
  close(s);
  return ntohs(a.sin_port);
}

std::string Omni() { return OMNI_BINARY; }

// A 5 s simulated flight at 320x200, made once per test process.
const std::string& Flight() {
  static const std::string path = [] {
    const std::string p = testing::MakeTempDir() + "/f.mcap";
    std::string out;
    EXPECT_EQ(testing::RunCommand(Omni() + " sim --scenario circle --duration 5 --resolution 320x200 --out " + p, &out), 0) << out;
    return p;
  }();
  return path;
}

nlohmann::json ReadJson(const std::string& path) {
  std::ifstream f(path);
  return nlohmann::json::parse(f, nullptr, false);
}

class ViewInterop : public ::testing::Test {
 protected:
  void SetUp() override {
    std::string out;
    if (testing::RunCommand("node --version", &out) != 0 || !testing::PathExists("tests/interop/node_modules/@foxglove/ws-protocol")) {
      if (Required()) FAIL() << "OMNI_REQUIRE_INTEROP=1 but node or tests/interop/node_modules is missing (run scripts/setup)";
      GTEST_SKIP() << "Node.js or tests/interop/node_modules missing (scripts/setup installs them)";
    }
  }
};

TEST_F(ViewInterop, OmniViewServesTheLogByteForByteToTheReferenceClient) {
  const std::string dir = testing::MakeTempDir();
  const std::string port = std::to_string(FreePort());
  std::string out;
  // The server plays the log once at 4x; the client (v1), a second one on foxglove.sdk.v1, a slow
  // one that never reads, and bad messages of every kind.
  const int code = testing::RunCommand(Omni() + " view " + Flight() + " --view " + port + " --once --rate 4 > " + dir + "/view.log 2>&1 & " +
                                           "node tests/interop/view_client.mjs ws://127.0.0.1:" + port + " " + dir + "/seen.json --log " + Flight() +
                                           " --bad --slow 1 --seconds 60; wait",
                                       &out);
  ASSERT_EQ(code, 0) << out;
  const nlohmann::json s = ReadJson(dir + "/seen.json");
  ASSERT_FALSE(s.is_discarded()) << out;
  EXPECT_EQ(s["subprotocol"], "foxglove.websocket.v1");
  EXPECT_EQ(s["other_subprotocol"], "foxglove.sdk.v1");
  EXPECT_TRUE(s["other_server_info"].get<bool>());
  EXPECT_TRUE(s["closed"].get<bool>()) << "the server did not finish the log (stalled by the slow client?)";
  EXPECT_TRUE(s["mismatches"].empty()) << s["mismatches"].dump();
  // Every message of the log, as the log holds it, the slow client notwithstanding.
  auto reader = formats::LogReader::Open(Flight());
  ASSERT_TRUE(reader.ok());
  EXPECT_EQ(s["compared"].get<uint64_t>(), (*reader)->mcap().statistics()->message_count);
  EXPECT_EQ(s["topics"]["/tf_static"]["count"], 1);
  EXPECT_EQ(s["topics"]["/tf_static"]["sample"]["transforms"].size(), 4u);
  EXPECT_EQ(s["topics"]["/cam0/image_raw"]["sample"]["width"], 320);
  EXPECT_EQ(s["topics"]["/imu0"]["count"], s["topics"]["/imu0"]["decoded"]);
  // Each bad message answered with an error status; the connection went on.
  int errors = 0;
  for (const auto& st : s["statuses"]) errors += st["level"] == 2;
  EXPECT_EQ(errors, s["bad_sent"].get<int>()) << s["statuses"].dump();
  std::ifstream log(dir + "/view.log");
  const std::string summary((std::istreambuf_iterator<char>(log)), {});
  EXPECT_NE(summary.find("dropped for slow clients"), std::string::npos) << summary;
}

// The playback controls from the reference client: a seek to the start is acknowledged and the
// timeline goes back; a rate out of range and a read-only parameter are refused with a status.
TEST_F(ViewInterop, SeekGoesBackAndOnlyTheControlsAreWritable) {
  const std::string dir = testing::MakeTempDir();
  const std::string port = std::to_string(FreePort());
  std::string out;
  const int code = testing::RunCommand(Omni() + " view " + Flight() + " --view " + port + " --once --rate 4 > " + dir + "/view.log 2>&1 & " +
                                           "node tests/interop/view_client.mjs ws://127.0.0.1:" + port + " " + dir + "/seen.json --topics /imu0 " +
                                           "--seek-after 500 --seconds 60; wait",
                                       &out);
  ASSERT_EQ(code, 0) << out;
  const nlohmann::json s = ReadJson(dir + "/seen.json");
  ASSERT_FALSE(s.is_discarded()) << out;
  EXPECT_TRUE(s["seek_ack"].get<bool>());
  EXPECT_TRUE(s["went_back"].get<bool>());
  EXPECT_TRUE(s["closed"].get<bool>());
  // The whole IMU stream after the seek: more than the log's 2501 samples in all.
  EXPECT_GT(s["topics"]["/imu0"]["count"].get<int>(), 2501);
  std::string statuses;
  for (const auto& st : s["statuses"]) statuses += st["message"].get<std::string>() + "\n";
  EXPECT_NE(statuses.find("must be in (0, 100]"), std::string::npos) << statuses;
  EXPECT_NE(statuses.find("'log' is read-only"), std::string::npos) << statuses;
}

TEST_F(ViewInterop, LiveReplayStreamsItsResultsAndKeepsEveryFrame) {
  const std::string dir = testing::MakeTempDir();
  const std::string port = std::to_string(FreePort());
  std::string out;
  const int code = testing::RunCommand(Omni() + " live --replay " + Flight() + " --no-depth --view " + port + " --out-log " + dir + "/results.mcap > " + dir +
                                           "/live.txt 2>&1 & node tests/interop/view_client.mjs ws://127.0.0.1:" + port + " " + dir +
                                           "/seen.json --slow 1 --seconds 90; wait",
                                       &out);
  ASSERT_EQ(code, 0) << out;
  const nlohmann::json s = ReadJson(dir + "/seen.json");
  ASSERT_FALSE(s.is_discarded()) << out;
  EXPECT_TRUE(s["closed"].get<bool>());
  EXPECT_TRUE(s["mismatches"].empty()) << s["mismatches"].dump();
  for (int c = 0; c < 4; ++c) {
    const std::string t = "/cam" + std::to_string(c) + "/image_raw/compressed";
    EXPECT_GE(s["topics"][t]["count"].get<int>(), 10) << t;  // ~4 Hz over 5 s.
    EXPECT_EQ(s["topics"][t]["sample"]["format"], "jpeg");
  }
  for (const char* t : {"/tf_static", "/imu0", "/vio/odometry", "/tf", "/vio/path", "/vio/tracks", "/vio/bias/gyro", "/diagnostics"}) {
    EXPECT_GE(s["topics"][t]["count"].get<int>(), 1) << t;
  }
  // The stream carries what the results log holds: every pose.
  std::string info;
  ASSERT_EQ(testing::RunCommand(Omni() + " info --json " + dir + "/results.mcap", &info), 0) << info;
  const nlohmann::json j = nlohmann::json::parse(info.substr(info.find('{')));
  for (const auto& t : j["topics"]) {
    if (t["topic"] == "/vio/odometry") EXPECT_EQ(t["count"], s["topics"]["/vio/odometry"]["count"]);
  }
  std::ifstream f(dir + "/live.txt");
  const std::string txt((std::istreambuf_iterator<char>(f)), {});
  EXPECT_NE(txt.find("(0 dropped)"), std::string::npos) << txt;  // VIO processed every frame set.
  EXPECT_NE(txt.find("view: "), std::string::npos) << txt;
}

}  // namespace
}  // namespace omni::viewer

namespace omni::viewer {
namespace {

// Every topic the shipped layout names (a panel's topic or a message path's topic) is one that
// OmniKit's logs carry (formats/topics.h, docs/reference/topics.md).
void CollectTopics(const nlohmann::json& j, std::vector<std::string>* out) {
  if (j.is_string()) {
    const std::string s = j.get<std::string>();
    if (s.size() > 1 && s[0] == '/') out->push_back(s.substr(0, s.find('.')));
  } else if (j.is_object()) {
    for (const auto& [k, v] : j.items()) {
      if (!k.empty() && k[0] == '/') out->push_back(k);  // The 3D panel's per-topic settings.
      CollectTopics(v, out);
    }
  } else if (j.is_array()) {
    for (const auto& v : j) CollectTopics(v, out);
  }
}

bool IsStreamOnly(const std::string& topic) {
  // "/cam<N>/image_raw/compressed"
  const std::string suffix = "/compressed";
  return topic.size() > suffix.size() && topic.compare(topic.size() - suffix.size(), suffix.size(), suffix) == 0 &&
         formats::CameraIndexOfTopic(topic.substr(0, topic.size() - suffix.size())) >= 0;
}

void CheckLayout(const std::string& path, bool stream) {
  std::ifstream f(path);
  ASSERT_TRUE(f.good()) << path;
  const nlohmann::json layout = nlohmann::json::parse(f, nullptr, false);
  ASSERT_FALSE(layout.is_discarded()) << path;
  std::vector<std::string> topics;
  CollectTopics(layout["configById"], &topics);
  EXPECT_GE(topics.size(), 10u);
  int cameras = 0;
  for (const std::string& t : topics) {
    if (stream && IsStreamOnly(t)) {
      ++cameras;
      continue;
    }
    EXPECT_NE(formats::FindTopicDoc(t), nullptr) << path << ": " << t << " is not a topic of OmniKit's logs";
    cameras += formats::CameraIndexOfTopic(t) >= 0;
  }
  EXPECT_EQ(cameras, 8) << path;  // The four cameras in image panels (two keys each).
  EXPECT_EQ(layout["configById"]["3D!scene"]["followTf"], "imu");
}

TEST(FoxgloveLayout, NamesOnlyTopicsTheLogsAndTheViewsHave) {
  CheckLayout("hw/omninxt/foxglove_layout.json", /*stream=*/false);
  CheckLayout("hw/omninxt/foxglove_layout_live.json", /*stream=*/true);
}

}  // namespace
}  // namespace omni::viewer
