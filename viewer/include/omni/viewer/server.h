#pragma once
// A Foxglove WebSocket server (protocol.h) on websocketpp + standalone asio: channels with their
// ROS 2 schemas and CDR payloads (the bytes a log holds), subscribe/unsubscribe, binary message
// data, time, declared parameters and latched channels (/tf_static) re-sent to each new
// subscriber. It never holds up its producer: Publish() only queues (bounded; the oldest message
// is dropped and counted when the server thread falls behind) and a client that does not read is
// skipped (and counted) once its socket buffer holds client_buffer_bytes.
//
//   ServerOptions o;  o.port = 8765;                  // 127.0.0.1 unless o.address says otherwise
//   OMNI_ASSIGN_OR_RETURN(auto server, FoxgloveServer::Start(o));
//   const uint32_t imu = server->AddChannel("/imu0", type.name, type.schema);
//   server->Publish(imu, t_ns, cdr_bytes);

#include <cstdint>
#include <functional>
#include <memory>
#include <set>
#include <string>
#include <vector>

#include "omni/core/status.h"
#include "omni/viewer/protocol.h"

namespace omni::viewer {

// The nice value of the viewer's threads (the server's, the previews' encoder): below live's depth
// stage (10) and VIO (0).
inline constexpr int kViewerNice = 15;
// Sets the calling thread's nice value to kViewerNice (Linux: per thread).
void LowerThisThreadsPriority();

struct ServerOptions {
  std::string address = "127.0.0.1";
  uint16_t port = 8765;  // 0: the system chooses (port() says which).
  std::string name = "omnikit";
  size_t client_buffer_bytes = 16u << 20;  // Per client: beyond it, its messages are dropped.
  size_t outbox_messages = 4096;           // Producer -> server thread.
  bool time = false;                       // Publishes Time frames (log playback).
  std::vector<Parameter> parameters;       // Declared, with their values.
  std::set<std::string> writable;          // The names a client may set; every other is refused.
  // Called on the server thread when a client sets a writable parameter; an error is sent back
  // to that client as a status message and the value is not changed.
  std::function<Status(const Parameter&)> on_set_parameter;
};

struct ServerStats {
  int clients = 0;              // Connected now.
  int connections = 0;          // Ever.
  uint64_t published = 0;       // Messages handed to Publish().
  uint64_t sent = 0;            // Message-data frames sent (one per subscriber).
  uint64_t dropped_outbox = 0;  // The server thread fell behind the producer.
  uint64_t dropped_slow = 0;    // A client's buffer was full.
  uint64_t bad_client_messages = 0;
  uint64_t subscriptions = 0;  // Ever.
};

class FoxgloveServer {
 public:
  // Binds and starts the server thread. Binding to a non-loopback address logs a warning (every
  // host that reaches it can watch the stream).
  static Result<std::unique_ptr<FoxgloveServer>> Start(ServerOptions options);
  ~FoxgloveServer();  // Stop().

  // Thread-safe. Advertised to the clients connected now and to every later one. A latched
  // channel's last message is sent to each new subscriber (tf_static, camera_info).
  uint32_t AddChannel(const std::string& topic, const std::string& schema_name, const std::string& schema, const std::string& encoding = "cdr",
                      const std::string& schema_encoding = "ros2msg", bool latched = false);
  // Thread-safe, never blocks on a client.
  void Publish(uint32_t channel, int64_t t_ns, std::string payload);
  void PublishTime(int64_t t_ns);
  // A parameter's new value from the server side (playback position), sent to its subscribers.
  void UpdateParameter(const Parameter& p);
  // Drops every queued message (a seek) before the next ones.
  void ClearQueue();

  // Nothing queued for the server thread.
  bool Idle() const;
  ServerStats stats() const;
  uint16_t port() const;
  std::string url() const;  // "ws://127.0.0.1:8765"
  void Stop();

 private:
  FoxgloveServer();
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace omni::viewer
