// The live stream of a run (docs/watching.md): a WebSocket server speaking
// the Foxglove WebSocket protocol (foxglove.websocket.v1, also accepted as
// foxglove.sdk.v1) on websocketpp with Asio. It streams the channels of the
// run's recording (RunRecorder feeds it as a RecordingSink), sends the time
// op as steps close, and serves `GET /` (the page of docs/watching.md).
//
// The run never waits for a client: a message is handed to the server's own
// thread and queued per client; a client whose unsent bytes exceed
// `client_buffer_bytes` is dropped (its subscriptions end, the connection is
// closed). Late joiners get what the channels hold (Latch): the static
// channels and the last whole maps with the changes since, the last robots,
// and the metrics and log so far (bounded).
#pragma once

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "run_recorder.hpp"

namespace cas::live {

// "[HOST:]PORT" (HOST defaults to 127.0.0.1; PORT 0 picks a free one).
// Throws std::invalid_argument naming what is wrong.
struct Address {
  std::string host = "127.0.0.1";
  std::uint16_t port = 0;
};
Address parse_address(const std::string& text);

// The page served at GET / (live/page.html): the connected region, a map,
// the robots with their paths and links and the error curve, live; a
// run.mcap dropped onto it is replayed with a slider. Nothing from outside.
const std::string& page();

struct Options {
  Address address;
  std::size_t client_buffer_bytes = 32u << 20;  // a client further behind than this is dropped
  std::size_t history_bytes = 8u << 20;         // per channel kept for late joiners (/metrics, /log)
  std::string name = "cas";                     // serverInfo's name
  std::string page = live::page();              // served at GET / (empty: 404)
};

// What the server counted (for logs and tests).
struct Stats {
  std::uint64_t clients_connected = 0, clients_dropped = 0, malformed_messages = 0;
  std::uint64_t messages_sent = 0, bytes_sent = 0;
};

class Server final : public RecordingSink {
 public:
  // Binds and starts serving (its own thread), and logs its addresses
  // ("live: ws://HOST:PORT/ ..."). Throws std::runtime_error naming the
  // address if it cannot listen.
  explicit Server(Options options);
  ~Server() override;  // stop(), if not done
  Server(const Server&) = delete;
  Server& operator=(const Server&) = delete;

  std::uint16_t port() const;  // the bound port (PORT 0 resolved)
  std::string url() const;     // ws://HOST:PORT/

  // RecordingSink: called by the recorder, in order, from one thread.
  void channels(const std::vector<SinkChannel>& all) override;
  void message(std::uint16_t channel, std::uint64_t log_time_ns, std::string_view data) override;
  void keyframe() override;
  void step_done(std::uint64_t t_ns) override;

  // The run is over: a status message to every client, their queues sent,
  // the connections closed (waiting at most `grace_ms` for slow ones), the
  // thread stopped. Idempotent.
  void stop(const std::string& status = "run finished", int grace_ms = 2000);

  Stats stats() const;
  // Blocks until some client has subscribed to every channel, or a second
  // after a client's first subscription (--live-wait), or
  // `timeout_s` passed (false then; < 0: no limit) or `give_up()` says so.
  bool wait_for_subscriber(double timeout_s, const std::function<bool()>& give_up = {});

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// The flags of a program that can stream (cas_sim, base_station):
//   --live [HOST:]PORT    the stream (and the page at http://HOST:PORT/)
//   --pace STEPS_PER_S    slows the run (default 10 with --live, else full speed; 0 = full speed)
//   --live-buffer-mb MB   a client further behind than this is dropped (32)
//   --live-wait           step 1 waits until a client has subscribed
struct Flags {
  std::string live;
  bool wait = false;  // --live-wait: step 1 waits for a first subscriber
  double pace = -1;   // not given
  double buffer_mb = 32;
  // The server's options (throws std::invalid_argument for a bad
  // address), and the pace in steps per second (0: full speed).
  Options options(std::string name) const;
  double steps_per_second() const { return pace >= 0 ? pace : (live.empty() ? 0 : 10); }
};

// Holds a loop to `steps_per_second` (0: never waits): wait(k) returns when
// step k is due, k / steps_per_second after the first call.
class Pacer {
 public:
  explicit Pacer(double steps_per_second) : rate_(steps_per_second) {}
  void wait(std::uint32_t step);

 private:
  double rate_;
  bool started_ = false;
  std::uint32_t first_ = 0;
  std::chrono::steady_clock::time_point t0_;
};

}  // namespace cas::live
