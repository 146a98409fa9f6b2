#include "omni/viewer/server.h"

// websocketpp on the standalone asio (libasio-dev); its headers only in this file.
#define ASIO_STANDALONE
#define _WEBSOCKETPP_CPP11_STL_
#include <websocketpp/config/asio_no_tls.hpp>
#include <websocketpp/server.hpp>

#include <sys/resource.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <deque>
#include <map>
#include <mutex>
#include <thread>

#include <fmt/format.h>

#include "omni/core/logging.h"

namespace omni::viewer {

void LowerThisThreadsPriority() {
  // Below the kernels (VIO nice 0, depth 10): on a busy machine the view gets what they leave,
  // and what it cannot send in time is dropped and counted, never waited for.
  setpriority(PRIO_PROCESS, static_cast<id_t>(gettid()), kViewerNice);
}

using WsServer = websocketpp::server<websocketpp::config::asio>;
using Hdl = websocketpp::connection_hdl;

struct FoxgloveServer::Impl {
  struct Client {
    std::map<uint32_t, uint32_t> subs;        // subscription id -> channel
    std::map<uint32_t, uint32_t> by_channel;  // channel -> subscription id
    std::set<std::string> param_subs;
    bool all_params = false;
  };
  struct Outgoing {
    uint32_t channel = 0;
    int64_t t_ns = 0;
    std::string payload;
  };

  ServerOptions o;
  WsServer ws;
  std::thread thread;
  uint16_t bound_port = 0;
  std::string session = std::to_string(std::chrono::system_clock::now().time_since_epoch().count());

  // Server-thread state.
  std::map<Hdl, Client, std::owner_less<Hdl>> clients;
  std::map<std::string, Parameter> params;

  // Shared with producers.
  mutable std::mutex mu;
  std::vector<ChannelInfo> channels;
  std::set<uint32_t> latched_channels;
  std::map<uint32_t, Outgoing> latched;  // Last message of each latched channel.
  std::deque<Outgoing> outbox;
  std::atomic<bool> drain_posted{false};
  ServerStats stats;
  bool stopped = false;

  void Send(Hdl h, const std::string& data, websocketpp::frame::opcode::value op) {
    websocketpp::lib::error_code ec;
    ws.send(h, data, op, ec);  // A closed connection: its close handler removes it.
  }
  void SendText(Hdl h, const std::string& s) { Send(h, s, websocketpp::frame::opcode::text); }
  void SendStatus(Hdl h, StatusLevel level, const std::string& msg) { SendText(h, StatusJson(level, msg)); }

  bool Full(Hdl h) {
    websocketpp::lib::error_code ec;
    WsServer::connection_ptr con = ws.get_con_from_hdl(h, ec);
    return ec || con->get_buffered_amount() > o.client_buffer_bytes;
  }

  void SendMessage(Hdl h, Client& c, const Outgoing& m) {
    const auto it = c.by_channel.find(m.channel);
    if (it == c.by_channel.end()) return;
    if (Full(h)) {
      std::lock_guard<std::mutex> l(mu);
      ++stats.dropped_slow;
      return;
    }
    Send(h, MessageDataFrame(it->second, static_cast<uint64_t>(std::max<int64_t>(m.t_ns, 0)), m.payload), websocketpp::frame::opcode::binary);
    std::lock_guard<std::mutex> l(mu);
    ++stats.sent;
  }

  void Drain() {
    drain_posted = false;
    std::deque<Outgoing> batch;
    {
      std::lock_guard<std::mutex> l(mu);
      batch.swap(outbox);
    }
    for (const Outgoing& m : batch) {
      for (auto& [h, c] : clients) SendMessage(h, c, m);
    }
  }

  void OnOpen(Hdl h) {
    clients[h] = Client{};
    std::vector<ChannelInfo> ch;
    {
      std::lock_guard<std::mutex> l(mu);
      ++stats.clients, ++stats.connections;
      ch = channels;
    }
    std::vector<std::string> caps = {"parameters", "parametersSubscribe"};
    if (o.time) caps.push_back("time");
    SendText(h, ServerInfoJson(o.name, caps, session));
    SendText(h, AdvertiseJson(ch));
  }

  void OnClose(Hdl h) {
    if (clients.erase(h) == 0) return;
    std::lock_guard<std::mutex> l(mu);
    --stats.clients;
  }

  void Subscribe(Hdl h, Client& c, const ClientMessage& m) {
    for (const auto& [id, channel] : m.subscriptions) {
      std::optional<Outgoing> last;
      bool known = false;
      {
        std::lock_guard<std::mutex> l(mu);
        for (const ChannelInfo& ci : channels) known = known || ci.id == channel;
        if (const auto it = latched.find(channel); it != latched.end()) last = it->second;
      }
      if (!known) {
        SendStatus(h, StatusLevel::kError, fmt::format("subscribe: channel {} is not advertised", channel));
      } else if (c.subs.count(id)) {
        SendStatus(h, StatusLevel::kError, fmt::format("subscribe: subscription id {} is in use", id));
      } else if (c.by_channel.count(channel)) {
        SendStatus(h, StatusLevel::kError, fmt::format("subscribe: channel {} is already subscribed (subscription {})", channel, c.by_channel[channel]));
      } else {
        c.subs[id] = channel;
        c.by_channel[channel] = id;
        {
          std::lock_guard<std::mutex> l(mu);
          ++stats.subscriptions;
        }
        if (last) SendMessage(h, c, *last);  // A latched channel's state for the newcomer.
      }
    }
  }

  void SetParameters(Hdl h, Client& c, const ClientMessage& m) {
    std::vector<Parameter> changed;
    for (const Parameter& p : m.parameters) {
      const auto it = params.find(p.name);
      if (it == params.end()) {
        SendStatus(h, StatusLevel::kError, fmt::format("setParameters: no parameter '{}'", p.name));
      } else if (!o.writable.count(p.name)) {
        SendStatus(h, StatusLevel::kError, fmt::format("setParameters: '{}' is read-only", p.name));
      } else if (it->second.type != p.type) {
        SendStatus(h, StatusLevel::kError,
                   fmt::format("setParameters: '{}' takes a {}", p.name,
                               it->second.type == Parameter::Type::kBool     ? "boolean"
                               : it->second.type == Parameter::Type::kNumber ? "number"
                                                                             : "string"));
      } else if (const omni::Status s = o.on_set_parameter ? o.on_set_parameter(p) : omni::Status::Ok(); !s.ok()) {
        SendStatus(h, StatusLevel::kError, fmt::format("setParameters: '{}': {}", p.name, s.message()));
      } else {
        it->second = p;
        changed.push_back(p);
      }
    }
    if (m.request_id) {
      std::vector<Parameter> all;
      for (const Parameter& p : m.parameters)
        if (params.count(p.name)) all.push_back(params[p.name]);
      SendText(h, ParameterValuesJson(all, m.request_id));
    }
    for (const Parameter& p : changed) Broadcast(p, &c);
  }

  void Broadcast(const Parameter& p, const Client* except) {
    for (auto& [h, c] : clients) {
      if (&c == except || !(c.all_params || c.param_subs.count(p.name))) continue;
      SendText(h, ParameterValuesJson({p}, std::nullopt));
    }
  }

  void Handle(Hdl h, Client& c, const ClientMessage& m) {
    switch (m.kind) {
      case ClientMessage::Kind::kSubscribe:
        return Subscribe(h, c, m);
      case ClientMessage::Kind::kUnsubscribe:
        for (uint32_t id : m.subscription_ids) {
          const auto it = c.subs.find(id);
          if (it == c.subs.end()) {
            SendStatus(h, StatusLevel::kWarning, fmt::format("unsubscribe: no subscription {}", id));
            continue;
          }
          c.by_channel.erase(it->second);
          c.subs.erase(it);
        }
        return;
      case ClientMessage::Kind::kGetParameters: {
        std::vector<Parameter> out;
        for (const auto& [name, p] : params)
          if (m.names.empty() || std::find(m.names.begin(), m.names.end(), name) != m.names.end()) out.push_back(p);
        return SendText(h, ParameterValuesJson(out, m.request_id));
      }
      case ClientMessage::Kind::kSetParameters:
        return SetParameters(h, c, m);
      case ClientMessage::Kind::kSubscribeParameterUpdates:
        if (m.names.empty()) c.all_params = true;
        c.param_subs.insert(m.names.begin(), m.names.end());
        return;
      case ClientMessage::Kind::kUnsubscribeParameterUpdates:
        if (m.names.empty()) c.all_params = false, c.param_subs.clear();
        for (const std::string& n : m.names) c.param_subs.erase(n);
        return;
      case ClientMessage::Kind::kRefused:
        return SendStatus(h, StatusLevel::kError,
                          fmt::format("'{}' is not accepted: OmniKit's viewer only streams (no client publishing, services or assets)", m.op));
    }
  }

  void OnMessage(Hdl h, WsServer::message_ptr msg) {
    const auto it = clients.find(h);
    if (it == clients.end()) return;
    const bool text = msg->get_opcode() == websocketpp::frame::opcode::text;
    Result<ClientMessage> m = text ? ParseClientText(msg->get_payload()) : ParseClientBinary(msg->get_payload());
    if (!m.ok()) {
      {
        std::lock_guard<std::mutex> l(mu);
        ++stats.bad_client_messages;
      }
      return SendStatus(h, StatusLevel::kError, m.status().message());
    }
    Handle(h, it->second, *m);
  }

  bool OnValidate(Hdl h) {
    websocketpp::lib::error_code ec;
    WsServer::connection_ptr con = ws.get_con_from_hdl(h, ec);
    if (ec) return false;
    const std::string chosen = ChooseSubprotocol(con->get_requested_subprotocols());
    if (chosen.empty()) {
      con->set_status(websocketpp::http::status_code::bad_request);
      con->set_body(std::string("OmniKit's viewer speaks the Foxglove WebSocket protocol: subprotocol ") + kSubprotocolV1 + " or " + kSubprotocolSdk);
      return false;
    }
    con->select_subprotocol(chosen, ec);
    return !ec;
  }
};

FoxgloveServer::FoxgloveServer() : impl_(std::make_unique<Impl>()) {}

FoxgloveServer::~FoxgloveServer() { Stop(); }

Result<std::unique_ptr<FoxgloveServer>> FoxgloveServer::Start(ServerOptions options) {
  std::unique_ptr<FoxgloveServer> s(new FoxgloveServer());
  Impl& im = *s->impl_;
  im.o = std::move(options);
  for (const Parameter& p : im.o.parameters) im.params[p.name] = p;
  WsServer& ws = im.ws;
  ws.clear_access_channels(websocketpp::log::alevel::all);
  ws.clear_error_channels(websocketpp::log::elevel::all);
  websocketpp::lib::error_code ec;
  ws.init_asio(ec);
  if (ec) return InternalError("viewer: " + ec.message());
  ws.set_reuse_addr(true);
  ws.set_max_message_size(kMaxTextBytes + 64);
  ws.set_validate_handler([&im](Hdl h) { return im.OnValidate(h); });
  ws.set_open_handler([&im](Hdl h) { im.OnOpen(h); });
  ws.set_close_handler([&im](Hdl h) { im.OnClose(h); });
  ws.set_fail_handler([&im](Hdl h) { im.OnClose(h); });
  ws.set_message_handler([&im](Hdl h, WsServer::message_ptr m) { im.OnMessage(h, m); });
  asio::error_code aec;
  const asio::ip::address addr = asio::ip::make_address(im.o.address, aec);
  if (aec) return InvalidArgumentError(fmt::format("--view: '{}' is not an IP address ({})", im.o.address, aec.message()));
  ws.listen(asio::ip::tcp::endpoint(addr, im.o.port), ec);
  if (ec) {
    return IoError(fmt::format("--view: cannot listen on {}:{}: {} (another viewer on that port? choose another with --view PORT)", im.o.address, im.o.port,
                               ec.message()));
  }
  const auto local = ws.get_local_endpoint(ec);
  im.bound_port = ec ? im.o.port : local.port();
  ws.start_accept(ec);
  if (ec) return IoError("viewer: cannot accept connections: " + ec.message());
  if (!addr.is_loopback()) {
    LogWarning(
        "viewer: listening on {}:{}: every host that reaches this address can watch the stream (bind 127.0.0.1 and tunnel it, e.g. ssh -L {}:localhost:{})",
        im.o.address, im.bound_port, im.bound_port, im.bound_port);
  }
  im.thread = std::thread([&im] {
    LowerThisThreadsPriority();
    try {
      im.ws.run();
    } catch (const std::exception& e) {
      LogError("viewer: the server thread stopped: {}", e.what());
    }
  });
  return s;
}

uint32_t FoxgloveServer::AddChannel(const std::string& topic, const std::string& schema_name, const std::string& schema, const std::string& encoding,
                                    const std::string& schema_encoding, bool latched) {
  Impl& im = *impl_;
  ChannelInfo ci;
  {
    std::lock_guard<std::mutex> l(im.mu);
    ci = {static_cast<uint32_t>(im.channels.size() + 1), topic, encoding, schema_name, schema, schema_encoding};
    im.channels.push_back(ci);
    if (latched) im.latched_channels.insert(ci.id);
    if (im.stopped) return ci.id;
  }
  asio::post(im.ws.get_io_service(), [&im, ci] {
    for (auto& [h, c] : im.clients) im.SendText(h, AdvertiseJson({ci}));
  });
  return ci.id;
}

void FoxgloveServer::Publish(uint32_t channel, int64_t t_ns, std::string payload) {
  Impl& im = *impl_;
  {
    std::lock_guard<std::mutex> l(im.mu);
    if (im.stopped) return;
    ++im.stats.published;
    Impl::Outgoing m{channel, t_ns, std::move(payload)};
    if (im.latched_channels.count(channel)) im.latched[channel] = m;
    if (im.stats.clients == 0) return;  // Nobody to send it to (latched ones are kept).
    if (im.outbox.size() >= im.o.outbox_messages) {
      im.outbox.pop_front();
      ++im.stats.dropped_outbox;
    }
    im.outbox.push_back(std::move(m));
  }
  if (!im.drain_posted.exchange(true)) asio::post(im.ws.get_io_service(), [&im] { im.Drain(); });
}

void FoxgloveServer::PublishTime(int64_t t_ns) {
  Impl& im = *impl_;
  {
    std::lock_guard<std::mutex> l(im.mu);
    if (im.stopped || im.stats.clients == 0) return;
  }
  asio::post(im.ws.get_io_service(), [&im, t_ns] {
    for (auto& [h, c] : im.clients) im.Send(h, TimeFrame(static_cast<uint64_t>(std::max<int64_t>(t_ns, 0))), websocketpp::frame::opcode::binary);
  });
}

void FoxgloveServer::UpdateParameter(const Parameter& p) {
  Impl& im = *impl_;
  {
    std::lock_guard<std::mutex> l(im.mu);
    if (im.stopped) return;
  }
  asio::post(im.ws.get_io_service(), [&im, p] {
    im.params[p.name] = p;
    im.Broadcast(p, nullptr);
  });
}

void FoxgloveServer::ClearQueue() {
  std::lock_guard<std::mutex> l(impl_->mu);
  impl_->outbox.clear();
}

bool FoxgloveServer::Idle() const {
  std::lock_guard<std::mutex> l(impl_->mu);
  return impl_->outbox.empty() && !impl_->drain_posted;
}

ServerStats FoxgloveServer::stats() const {
  std::lock_guard<std::mutex> l(impl_->mu);
  return impl_->stats;
}

uint16_t FoxgloveServer::port() const { return impl_->bound_port; }

std::string FoxgloveServer::url() const {
  const std::string& a = impl_->o.address;
  return fmt::format("ws://{}:{}", a.find(':') != std::string::npos ? "[" + a + "]" : a, impl_->bound_port);
}

void FoxgloveServer::Stop() {
  Impl& im = *impl_;
  {
    std::lock_guard<std::mutex> l(im.mu);
    if (im.stopped) return;
    im.stopped = true;
  }
  asio::post(im.ws.get_io_service(), [&im] {
    websocketpp::lib::error_code ec;
    im.ws.stop_listening(ec);
    for (auto& [h, c] : im.clients) im.ws.close(h, websocketpp::close::status::going_away, "server stopped", ec);
  });
  // The closes finish, then run() returns; a client that never answers is cut after a second.
  std::thread watchdog;
  if (im.thread.joinable()) {
    std::atomic<bool> joined{false};
    watchdog = std::thread([&im, &joined] {
      for (int i = 0; i < 20 && !joined; ++i) std::this_thread::sleep_for(std::chrono::milliseconds(50));
      if (!joined) im.ws.stop();
    });
    im.thread.join();
    joined = true;
    watchdog.join();
  }
}

}  // namespace omni::viewer
