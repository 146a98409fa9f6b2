// libFuzzer target: arbitrary client messages through the Foxglove viewer's parser (what any host
// that reaches `--view` can send). Byte 0 picks a text (even) or binary (odd) message. Properties:
// no crash, no exception, bounded output; a subscribe that parses, written back as JSON, parses to
// the same subscriptions.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string>

#include "omni/viewer/protocol.h"

using namespace omni::viewer;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size == 0) return 0;
  const std::string body(reinterpret_cast<const char*>(data) + 1, size - 1);
  omni::Result<ClientMessage> m = (data[0] & 1) ? ParseClientBinary(body) : ParseClientText(body);
  if (!m.ok()) return 0;
  if (m->subscriptions.size() > kMaxItems || m->parameters.size() > kMaxItems || m->names.size() > kMaxItems) std::abort();
  if (m->kind == ClientMessage::Kind::kSubscribe) {
    std::string again = R"({"op":"subscribe","subscriptions":[)";
    for (size_t i = 0; i < m->subscriptions.size(); ++i) {
      again += (i ? "," : "") + std::string(R"({"id":)") + std::to_string(m->subscriptions[i].first) + R"(,"channelId":)" +
               std::to_string(m->subscriptions[i].second) + "}";
    }
    again += "]}";
    omni::Result<ClientMessage> back = ParseClientText(again);
    if (!back.ok() || back->subscriptions != m->subscriptions) std::abort();
  }
  return 0;
}
