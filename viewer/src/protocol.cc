#include "omni/viewer/protocol.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

namespace omni::viewer {
namespace {

using nlohmann::json;

Status Bad(const std::string& op, const std::string& what) { return InvalidArgumentError(op + ": " + what); }

// An unsigned 32-bit integer field (JSON numbers may be doubles: 3.0 passes, 3.5 does not).
Result<uint32_t> U32(const json& j, const std::string& op, const std::string& where) {
  if (j.is_number_unsigned() && j.get<uint64_t>() <= std::numeric_limits<uint32_t>::max()) return static_cast<uint32_t>(j.get<uint64_t>());
  if (j.is_number_float()) {
    const double d = j.get<double>();
    if (std::isfinite(d) && d >= 0 && d <= std::numeric_limits<uint32_t>::max() && std::floor(d) == d) return static_cast<uint32_t>(d);
  }
  return Bad(op, where + " is not an unsigned 32-bit integer");
}

Result<const json*> Array(const json& msg, const char* key, const std::string& op) {
  const auto it = msg.find(key);
  if (it == msg.end()) return Bad(op, fmt::format("'{}' is missing", key));
  if (!it->is_array()) return Bad(op, fmt::format("'{}' is not an array", key));
  if (it->size() > kMaxItems) return Bad(op, fmt::format("'{}' has {} items, at most {} are taken", key, it->size(), kMaxItems));
  return &*it;
}

Result<std::vector<std::string>> Names(const json& msg, const std::string& op, bool required) {
  std::vector<std::string> names;
  if (!required && !msg.contains("parameterNames")) return names;
  OMNI_ASSIGN_OR_RETURN(const json* arr, Array(msg, "parameterNames", op));
  for (size_t i = 0; i < arr->size(); ++i) {
    if (!(*arr)[i].is_string()) return Bad(op, fmt::format("parameterNames[{}] is not a string", i));
    names.push_back((*arr)[i].get<std::string>());
  }
  return names;
}

Result<std::optional<std::string>> RequestId(const json& msg, const std::string& op) {
  const auto it = msg.find("id");
  if (it == msg.end() || it->is_null()) return std::optional<std::string>();
  if (!it->is_string()) return Bad(op, "'id' is not a string");
  return std::optional<std::string>(it->get<std::string>());
}

Result<Parameter> ParseParameter(const json& p, const std::string& op, size_t i) {
  const std::string where = fmt::format("parameters[{}]", i);
  if (!p.is_object()) return Bad(op, where + " is not an object");
  const auto name = p.find("name");
  if (name == p.end() || !name->is_string()) return Bad(op, where + ".name is missing or not a string");
  Parameter out;
  out.name = name->get<std::string>();
  const auto value = p.find("value");
  if (value == p.end()) return Bad(op, fmt::format("{} ('{}'): unsetting a parameter is not supported", where, out.name));
  if (value->is_boolean()) {
    out.type = Parameter::Type::kBool;
    out.boolean = value->get<bool>();
  } else if (value->is_number()) {
    out.number = value->get<double>();
    if (!std::isfinite(out.number)) return Bad(op, fmt::format("{} ('{}') is not finite", where, out.name));
  } else if (value->is_string()) {
    out.type = Parameter::Type::kString;
    out.string = value->get<std::string>();
  } else {
    return Bad(op, fmt::format("{} ('{}'): only numbers, booleans and strings are taken", where, out.name));
  }
  return out;
}

Result<ClientMessage> ParseSubscribe(const json& msg, ClientMessage out) {
  OMNI_ASSIGN_OR_RETURN(const json* subs, Array(msg, "subscriptions", out.op));
  for (size_t i = 0; i < subs->size(); ++i) {
    const json& s = (*subs)[i];
    const std::string where = fmt::format("subscriptions[{}]", i);
    if (!s.is_object() || !s.contains("id") || !s.contains("channelId")) return Bad(out.op, where + " needs 'id' and 'channelId'");
    OMNI_ASSIGN_OR_RETURN(const uint32_t id, U32(s["id"], out.op, where + ".id"));
    OMNI_ASSIGN_OR_RETURN(const uint32_t channel, U32(s["channelId"], out.op, where + ".channelId"));
    out.subscriptions.emplace_back(id, channel);
  }
  out.kind = ClientMessage::Kind::kSubscribe;
  return out;
}

Result<ClientMessage> ParseObject(const json& msg) {
  if (!msg.is_object()) return InvalidArgumentError("a client text message must be a JSON object");
  const auto op_it = msg.find("op");
  if (op_it == msg.end() || !op_it->is_string()) return InvalidArgumentError("a client message needs a string 'op'");
  ClientMessage out;
  out.op = op_it->get<std::string>();
  const std::string& op = out.op;
  if (op == "subscribe") return ParseSubscribe(msg, std::move(out));
  if (op == "unsubscribe") {
    OMNI_ASSIGN_OR_RETURN(const json* ids, Array(msg, "subscriptionIds", op));
    for (size_t i = 0; i < ids->size(); ++i) {
      OMNI_ASSIGN_OR_RETURN(const uint32_t id, U32((*ids)[i], op, fmt::format("subscriptionIds[{}]", i)));
      out.subscription_ids.push_back(id);
    }
    out.kind = ClientMessage::Kind::kUnsubscribe;
    return out;
  }
  if (op == "getParameters" || op == "subscribeParameterUpdates" || op == "unsubscribeParameterUpdates") {
    OMNI_ASSIGN_OR_RETURN(out.names, Names(msg, op, op != "getParameters"));
    if (op == "getParameters") {
      OMNI_ASSIGN_OR_RETURN(out.request_id, RequestId(msg, op));
    }
    out.kind = op == "getParameters"               ? ClientMessage::Kind::kGetParameters
               : op == "subscribeParameterUpdates" ? ClientMessage::Kind::kSubscribeParameterUpdates
                                                   : ClientMessage::Kind::kUnsubscribeParameterUpdates;
    return out;
  }
  if (op == "setParameters") {
    OMNI_ASSIGN_OR_RETURN(const json* params, Array(msg, "parameters", op));
    for (size_t i = 0; i < params->size(); ++i) {
      OMNI_ASSIGN_OR_RETURN(Parameter p, ParseParameter((*params)[i], op, i));
      out.parameters.push_back(std::move(p));
    }
    OMNI_ASSIGN_OR_RETURN(out.request_id, RequestId(msg, op));
    out.kind = ClientMessage::Kind::kSetParameters;
    return out;
  }
  // advertise / unadvertise (client publishing), services, connection graph, assets: not offered.
  out.kind = ClientMessage::Kind::kRefused;
  return out;
}

template <typename T>
void PutLE(std::string* s, T v) {
  char b[sizeof(T)];
  for (size_t i = 0; i < sizeof(T); ++i) b[i] = static_cast<char>((static_cast<uint64_t>(v) >> (8 * i)) & 0xFF);
  s->append(b, sizeof(T));
}

}  // namespace

std::string ChooseSubprotocol(const std::vector<std::string>& offered) {
  for (const char* p : {kSubprotocolV1, kSubprotocolSdk}) {
    if (std::find(offered.begin(), offered.end(), p) != offered.end()) return p;
  }
  return "";
}

Result<ClientMessage> ParseClientText(std::string_view text) {
  if (text.size() > kMaxTextBytes) return InvalidArgumentError(fmt::format("a client message of {} bytes (at most {} are taken)", text.size(), kMaxTextBytes));
  // No exceptions out of the parser, and a depth limit: nesting beyond it is refused.
  int depth = 0, max_depth = 0;
  const json msg = json::parse(
      text.begin(), text.end(),
      [&](int d, json::parse_event_t e, json&) {
        if (e == json::parse_event_t::object_start || e == json::parse_event_t::array_start) max_depth = std::max(max_depth, ++depth), (void)d;
        if (e == json::parse_event_t::object_end || e == json::parse_event_t::array_end) --depth;
        return max_depth <= 16;
      },
      /*allow_exceptions=*/false);
  if (max_depth > 16) return InvalidArgumentError("a client message nested deeper than 16 levels");
  if (msg.is_discarded()) return InvalidArgumentError("a client text message that is not JSON");
  return ParseObject(msg);
}

Result<ClientMessage> ParseClientBinary(std::string_view bytes) {
  if (bytes.empty()) return InvalidArgumentError("an empty binary client message");
  const uint8_t opcode = static_cast<uint8_t>(bytes[0]);
  ClientMessage out;
  out.op = fmt::format("binary opcode 0x{:02x}", opcode);
  if (opcode == 0x01) {  // client message data: uint32 channel id, payload
    if (bytes.size() < 5) return InvalidArgumentError(out.op + " (client message data): shorter than its 5-byte header");
    out.op += " (client message data)";
    return out;
  }
  if (opcode == 0x02) {  // service call request: uint32 service, uint32 call, uint32 encoding length, encoding, payload
    if (bytes.size() < 13) return InvalidArgumentError(out.op + " (service call request): shorter than its 13-byte header");
    uint32_t n = 0;
    std::memcpy(&n, bytes.data() + 9, 4);  // Little-endian hosts (x86-64, aarch64).
    if (n > bytes.size() - 13)
      return InvalidArgumentError(fmt::format("{} (service call request): encoding of {} bytes in a {}-byte message", out.op, n, bytes.size()));
    out.op += " (service call request)";
    return out;
  }
  return InvalidArgumentError(out.op + ": not a client opcode of the protocol");
}

std::string ServerInfoJson(const std::string& name, const std::vector<std::string>& capabilities, const std::string& session_id) {
  return json{{"op", "serverInfo"}, {"name", name}, {"capabilities", capabilities}, {"sessionId", session_id}, {"metadata", json::object()}}.dump();
}

std::string AdvertiseJson(const std::vector<ChannelInfo>& channels) {
  json arr = json::array();
  for (const ChannelInfo& c : channels) {
    arr.push_back({{"id", c.id},
                   {"topic", c.topic},
                   {"encoding", c.encoding},
                   {"schemaName", c.schema_name},
                   {"schema", c.schema},
                   {"schemaEncoding", c.schema_encoding}});
  }
  return json{{"op", "advertise"}, {"channels", arr}}.dump(-1, ' ', false, json::error_handler_t::replace);
}

std::string StatusJson(StatusLevel level, const std::string& message) {
  return json{{"op", "status"}, {"level", static_cast<int>(level)}, {"message", message}}.dump(-1, ' ', false, json::error_handler_t::replace);
}

std::string ParameterValuesJson(const std::vector<Parameter>& parameters, const std::optional<std::string>& request_id) {
  json arr = json::array();
  for (const Parameter& p : parameters) {
    json v = p.type == Parameter::Type::kBool ? json(p.boolean) : p.type == Parameter::Type::kString ? json(p.string) : json(p.number);
    json item = {{"name", p.name}, {"value", v}};
    if (p.type == Parameter::Type::kNumber) item["type"] = "float64";
    arr.push_back(item);
  }
  json out = {{"op", "parameterValues"}, {"parameters", arr}};
  if (request_id) out["id"] = *request_id;
  return out.dump(-1, ' ', false, json::error_handler_t::replace);
}

std::string MessageDataFrame(uint32_t subscription_id, uint64_t t_ns, std::string_view payload) {
  std::string s;
  s.reserve(13 + payload.size());
  s.push_back(0x01);
  PutLE(&s, subscription_id);
  PutLE(&s, t_ns);
  s.append(payload);
  return s;
}

std::string TimeFrame(uint64_t t_ns) {
  std::string s(1, 0x02);
  PutLE(&s, t_ns);
  return s;
}

Result<std::pair<std::string, uint16_t>> ParseViewAddress(const std::string& spec) {
  std::string addr = "127.0.0.1", port = spec;
  if (const size_t colon = spec.rfind(':'); colon != std::string::npos) {
    addr = spec.substr(0, colon);
    port = spec.substr(colon + 1);
    if (addr.size() >= 2 && addr.front() == '[' && addr.back() == ']') addr = addr.substr(1, addr.size() - 2);  // [::1]:8765
    if (addr.empty()) return InvalidArgumentError("--view '" + spec + "': an address before ':' (or only a port: --view 8765)");
  }
  if (port.empty() || port.size() > 5 || port.find_first_not_of("0123456789") != std::string::npos || std::stoi(port) > 65535) {
    return InvalidArgumentError("--view '" + spec + "': the port must be a number 0..65535 ([ADDR:]PORT, e.g. 8765 or 0.0.0.0:8765)");
  }
  return std::make_pair(addr, static_cast<uint16_t>(std::stoi(port)));
}

}  // namespace omni::viewer
