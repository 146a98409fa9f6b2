#pragma once
// The Foxglove WebSocket protocol (foxglove.websocket.v1, and foxglove.sdk.v1 as Lichtblick names
// it): what a client may send, parsed without trusting a byte of it, and what the server sends.
// No sockets here: server.h moves these over websocketpp; the parser is fuzzed on its own
// (fuzz/viewer_fuzzer.cc).
//
//   Result<ClientMessage> m = ParseClientText(R"({"op":"subscribe","subscriptions":[{"id":1,"channelId":3}]})");
//   std::string frame = MessageDataFrame(/*subscription=*/1, t_ns, cdr_bytes);   // binary opcode 0x01

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "omni/core/status.h"

namespace omni::viewer {

inline constexpr const char* kSubprotocolV1 = "foxglove.websocket.v1";
inline constexpr const char* kSubprotocolSdk = "foxglove.sdk.v1";
// The subprotocol the server speaks among those a client offers ("" when none).
std::string ChooseSubprotocol(const std::vector<std::string>& offered);

// A parameter: a number, a bool or a string (the types OmniKit declares).
struct Parameter {
  std::string name;
  enum class Type { kNumber, kBool, kString } type = Type::kNumber;
  double number = 0;
  bool boolean = false;
  std::string string;
};

struct ClientMessage {
  enum class Kind {
    kSubscribe,                    // subscriptions
    kUnsubscribe,                  // subscription_ids
    kGetParameters,                // names (empty: all), request_id
    kSetParameters,                // parameters, request_id
    kSubscribeParameterUpdates,    // names
    kUnsubscribeParameterUpdates,  // names
    kRefused,                      // A valid message of a capability the server does not offer (op names it).
  };
  Kind kind = Kind::kRefused;
  std::string op;                                            // The JSON op, or "binary 0x01" ...
  std::vector<std::pair<uint32_t, uint32_t>> subscriptions;  // {subscription id, channel id}
  std::vector<uint32_t> subscription_ids;
  std::vector<std::string> names;
  std::vector<Parameter> parameters;
  std::optional<std::string> request_id;
};

// A text (JSON) client message. Errors name what is wrong ("subscribe: subscriptions[2].channelId
// is not an unsigned 32-bit integer"), never throw; sizes are bounded (kMaxItems per array).
inline constexpr size_t kMaxItems = 10000;
inline constexpr size_t kMaxTextBytes = 1 << 20;
Result<ClientMessage> ParseClientText(std::string_view text);
// A binary client message (opcode 0x01 client message data, 0x02 service call request): well-formed
// ones come back kRefused (OmniKit offers neither capability), malformed ones as an error.
Result<ClientMessage> ParseClientBinary(std::string_view bytes);

// --- Server messages --------------------------------------------------------------------------

struct ChannelInfo {
  uint32_t id = 0;
  std::string topic;
  std::string encoding;         // "cdr"
  std::string schema_name;      // "sensor_msgs/msg/Image"
  std::string schema;           // ros2msg text
  std::string schema_encoding;  // "ros2msg"
};

std::string ServerInfoJson(const std::string& name, const std::vector<std::string>& capabilities, const std::string& session_id);
std::string AdvertiseJson(const std::vector<ChannelInfo>& channels);
enum class StatusLevel { kInfo = 0, kWarning = 1, kError = 2 };
std::string StatusJson(StatusLevel level, const std::string& message);
std::string ParameterValuesJson(const std::vector<Parameter>& parameters, const std::optional<std::string>& request_id);
// Binary: 0x01, uint32 subscription id, uint64 timestamp ns, payload (little-endian).
std::string MessageDataFrame(uint32_t subscription_id, uint64_t t_ns, std::string_view payload);
// Binary: 0x02, uint64 timestamp ns.
std::string TimeFrame(uint64_t t_ns);

// "[ADDR:]PORT" (`--view 8765`, `--view 0.0.0.0:8765`) -> {address, port}; 127.0.0.1 without an
// address; port 0 lets the system choose.
Result<std::pair<std::string, uint16_t>> ParseViewAddress(const std::string& spec);

}  // namespace omni::viewer
