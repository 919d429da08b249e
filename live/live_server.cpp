#include "live_server.hpp"

#include <spdlog/spdlog.h>

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstring>
#include <deque>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <stdexcept>
#include <thread>
#include <websocketpp/config/asio_no_tls.hpp>
#include <websocketpp/server.hpp>

namespace cas::live {

namespace {

using WsServer = websocketpp::server<websocketpp::config::asio>;
using Hdl = websocketpp::connection_hdl;
using Bytes = std::shared_ptr<const std::string>;

constexpr const char* kSubprotocols[] = {"foxglove.websocket.v1", "foxglove.sdk.v1"};
constexpr std::uint8_t kMessageData = 0x01, kTime = 0x02;

void put_le(std::string& out, std::uint64_t v, int bytes) {
  for (int i = 0; i < bytes; ++i) out.push_back(static_cast<char>((v >> (8 * i)) & 0xff));
}

std::string message_frame(std::uint32_t subscription, std::uint64_t t_ns, std::string_view payload) {
  std::string f;
  f.reserve(13 + payload.size());
  f.push_back(static_cast<char>(kMessageData));
  put_le(f, subscription, 4);
  put_le(f, t_ns, 8);
  f.append(payload);
  return f;
}

std::string time_frame(std::uint64_t t_ns) {
  std::string f(1, static_cast<char>(kTime));
  put_le(f, t_ns, 8);
  return f;
}

}  // namespace

Address parse_address(const std::string& text) {
  Address a;
  std::string port = text;
  if (const auto colon = text.rfind(':'); colon != std::string::npos) {
    a.host = text.substr(0, colon);
    port = text.substr(colon + 1);
    if (a.host.size() >= 2 && a.host.front() == '[' && a.host.back() == ']') a.host = a.host.substr(1, a.host.size() - 2);
    if (a.host.empty()) throw std::invalid_argument("--live '" + text + "': the host before ':' is empty");
  }
  if (port.empty() || port.find_first_not_of("0123456789") != std::string::npos || port.size() > 5 ||
      std::stoul(port) > 65535)
    throw std::invalid_argument("--live '" + text + "': the port must be a number from 0 to 65535 ([HOST:]PORT)");
  a.port = static_cast<std::uint16_t>(std::stoul(port));
  return a;
}

struct Server::Impl {
  Options options;
  WsServer ws;
  std::thread thread;
  std::uint16_t port = 0;

  // Only on the server's thread:
  struct Client {
    std::map<std::uint32_t, std::uint16_t> channel_of;  // subscription id -> channel
    std::map<std::uint16_t, std::uint32_t> sub_of;      // channel -> subscription id
  };
  std::map<Hdl, Client, std::owner_less<Hdl>> clients;
  std::vector<SinkChannel> channels;
  struct Held {
    SinkChannel::Keep keep = SinkChannel::Keep::kLast;
    std::deque<std::pair<std::uint64_t, Bytes>> messages;  // (log time, payload)
    std::size_t bytes = 0;
  };
  std::map<std::uint16_t, Held> held;
  std::uint64_t now_ns = 0;
  bool stopping = false;

  std::atomic<int> open{0};  // connections not yet closed
  std::mutex subscribed_mutex;
  std::condition_variable subscribed_cv;
  // When some client first subscribed, and whether one subscribed to every channel.
  std::optional<std::chrono::steady_clock::time_point> first_subscription;
  bool subscribed_all = false;
  mutable std::mutex stats_mutex;
  Stats stats;

  template <class F>
  void post(F&& f) {
    boost::asio::post(ws.get_io_service(), std::forward<F>(f));
  }

  void count(const std::function<void(Stats&)>& f) {
    std::lock_guard<std::mutex> lock(stats_mutex);
    f(stats);
  }

  void send_text(Hdl h, const std::string& text) {
    websocketpp::lib::error_code ec;
    ws.send(h, text, websocketpp::frame::opcode::text, ec);
  }
  void status(Hdl h, int level, const std::string& text) {
    send_text(h, nlohmann::json{{"op", "status"}, {"level", level}, {"message", text}}.dump());
  }

  // A binary frame to one client; false if that dropped it.
  bool send_binary(Hdl h, const std::string& frame) {
    websocketpp::lib::error_code ec;
    ws.send(h, frame.data(), frame.size(), websocketpp::frame::opcode::binary, ec);
    if (ec) return false;
    auto con = ws.get_con_from_hdl(h, ec);
    if (ec) return false;
    count([&](Stats& s) { ++s.messages_sent, s.bytes_sent += frame.size(); });
    if (con->get_buffered_amount() > options.client_buffer_bytes) {
      drop(h, "too slow: more than " + std::to_string(options.client_buffer_bytes >> 20) + " MiB unsent");
      return false;
    }
    return true;
  }

  void drop(Hdl h, const std::string& why) {
    if (clients.erase(h) == 0) return;
    count([](Stats& s) { ++s.clients_dropped; });
    spdlog::warn("live: dropped a client: {}", why);
    websocketpp::lib::error_code ec;
    ws.close(h, websocketpp::close::status::going_away, why, ec);
  }

  std::string advertise_text() const {
    nlohmann::json list = nlohmann::json::array();
    for (const auto& c : channels)
      list.push_back({{"id", c.id},
                      {"topic", c.topic},
                      {"encoding", "json"},
                      {"schemaName", c.schema_name},
                      {"schemaEncoding", "jsonschema"},
                      {"schema", c.schema}});
    return nlohmann::json{{"op", "advertise"}, {"channels", list}}.dump();
  }

  void on_open(Hdl h) {
    ++open;
    if (stopping) {
      websocketpp::lib::error_code ec;
      ws.close(h, websocketpp::close::status::going_away, "the run is over", ec);
      return;
    }
    clients[h];
    count([](Stats& s) { ++s.clients_connected; });
    send_text(h, nlohmann::json{{"op", "serverInfo"},
                                {"name", options.name},
                                {"capabilities", {"time"}},
                                {"supportedEncodings", nlohmann::json::array()},
                                {"metadata", nlohmann::json::object()},
                                {"sessionId", std::to_string(port)}}
                     .dump());
    if (!channels.empty()) send_text(h, advertise_text());
    if (now_ns > 0) send_binary(h, time_frame(now_ns));
  }

  void on_closed(Hdl h) {
    clients.erase(h);
    --open;
  }

  void malformed(Hdl h, const std::string& why) {
    count([](Stats& s) { ++s.malformed_messages; });
    spdlog::warn("live: ignored a client's message: {}", why);
    status(h, 1, "ignored: " + why);
  }

  void on_message(Hdl h, WsServer::message_ptr msg) {
    const auto it = clients.find(h);
    if (it == clients.end()) return;
    if (msg->get_opcode() != websocketpp::frame::opcode::text)
      return malformed(h, "a binary message (this server takes no client data)");
    nlohmann::json j = nlohmann::json::parse(msg->get_payload(), nullptr, /*allow_exceptions=*/false);
    if (!j.is_object() || !j.contains("op") || !j["op"].is_string())
      return malformed(h, "not a JSON object with a string \"op\"");
    const std::string op = j["op"];
    if (op == "subscribe") {
      if (!j.contains("subscriptions") || !j["subscriptions"].is_array())
        return malformed(h, "subscribe without a \"subscriptions\" array");
      for (const auto& s : j["subscriptions"]) {
        if (!s.is_object() || !s.contains("id") || !s.contains("channelId") || !s["id"].is_number_unsigned() ||
            !s["channelId"].is_number_unsigned()) {
          malformed(h, "a subscription needs unsigned \"id\" and \"channelId\"");
          continue;
        }
        const auto sub = s["id"].get<std::uint64_t>(), ch = s["channelId"].get<std::uint64_t>();
        if (sub > 0xffffffffu || held.count(static_cast<std::uint16_t>(ch)) == 0 || ch > 0xffff) {
          malformed(h, "subscription " + std::to_string(sub) + " to unknown channel " + std::to_string(ch));
          continue;
        }
        auto& c = it->second;
        const auto channel = static_cast<std::uint16_t>(ch);
        if (c.channel_of.count(static_cast<std::uint32_t>(sub)) || c.sub_of.count(channel)) {
          malformed(h, "subscription id " + std::to_string(sub) + " or channel " + std::to_string(ch) + " in use");
          continue;
        }
        c.channel_of[static_cast<std::uint32_t>(sub)] = channel;
        c.sub_of[channel] = static_cast<std::uint32_t>(sub);
        {
          std::lock_guard<std::mutex> lock(subscribed_mutex);
          if (!first_subscription) first_subscription = std::chrono::steady_clock::now();
          if (c.sub_of.size() == channels.size()) subscribed_all = true;
        }
        subscribed_cv.notify_all();
        // What the channel holds, at once (a late joiner's catch-up).
        for (const auto& [t, bytes] : held[channel].messages)
          if (!send_binary(h, message_frame(static_cast<std::uint32_t>(sub), t, *bytes))) return;
      }
    } else if (op == "unsubscribe") {
      if (!j.contains("subscriptionIds") || !j["subscriptionIds"].is_array())
        return malformed(h, "unsubscribe without a \"subscriptionIds\" array");
      auto& c = it->second;
      for (const auto& id : j["subscriptionIds"]) {
        if (!id.is_number_unsigned() || !c.channel_of.count(id.get<std::uint32_t>())) {
          malformed(h, "unsubscribe of an unknown subscription " + id.dump());
          continue;
        }
        const auto sub = id.get<std::uint32_t>();
        c.sub_of.erase(c.channel_of[sub]);
        c.channel_of.erase(sub);
      }
    } else {
      malformed(h, "unsupported op \"" + op + "\"");
    }
  }

  bool on_validate(Hdl h) {
    auto con = ws.get_con_from_hdl(h);
    for (const auto& want : con->get_requested_subprotocols())
      for (const char* have : kSubprotocols)
        if (want == have) {
          con->select_subprotocol(want);
          return true;
        }
    con->set_status(websocketpp::http::status_code::bad_request);
    con->set_body("use the subprotocol foxglove.websocket.v1 (or foxglove.sdk.v1)\n");
    return false;
  }

  void on_http(Hdl h) {
    auto con = ws.get_con_from_hdl(h);
    const std::string& uri = con->get_resource();
    if ((uri == "/" || uri == "/index.html") && !options.page.empty()) {
      con->set_status(websocketpp::http::status_code::ok);
      con->append_header("Content-Type", "text/html; charset=utf-8");
      con->append_header("Cache-Control", "no-store");
      con->set_body(options.page);
    } else {
      con->set_status(websocketpp::http::status_code::not_found);
      con->append_header("Content-Type", "text/plain");
      con->set_body("not found: " + uri + "\n");
    }
  }

  // On the server's thread: a message to its subscribers, and kept as its
  // channel keeps them.
  void publish(std::uint16_t channel, std::uint64_t t, const Bytes& bytes) {
    auto& h = held[channel];
    if (h.keep == SinkChannel::Keep::kLast) h.messages.clear(), h.bytes = 0;
    h.messages.emplace_back(t, bytes);
    h.bytes += bytes->size();
    while (h.messages.size() > 1 && h.bytes > options.history_bytes) {
      h.bytes -= h.messages.front().second->size();
      h.messages.pop_front();
    }
    // send_binary may drop a client (erase it from clients): send after the walk.
    std::vector<Hdl> subscribers;
    for (auto& [hdl, c] : clients)
      if (c.sub_of.count(channel)) subscribers.push_back(hdl);
    for (const auto& hdl : subscribers) {
      const auto c = clients.find(hdl);
      if (c == clients.end()) continue;
      send_binary(hdl, message_frame(c->second.sub_of[channel], t, *bytes));
    }
  }
};

Server::Server(Options options) : impl_(std::make_unique<Impl>()) {
  auto& m = *impl_;
  m.options = std::move(options);
  m.ws.clear_access_channels(websocketpp::log::alevel::all);
  m.ws.clear_error_channels(websocketpp::log::elevel::all);
  m.ws.init_asio();
  m.ws.set_reuse_addr(true);
  m.ws.set_max_message_size(1 << 20);  // a client's messages are small: anything larger is hostile
  m.ws.set_close_handshake_timeout(1000);
  m.ws.set_open_handshake_timeout(5000);
  m.ws.set_validate_handler([&m](Hdl h) { return m.on_validate(h); });
  m.ws.set_http_handler([&m](Hdl h) { m.on_http(h); });
  m.ws.set_open_handler([&m](Hdl h) { m.on_open(h); });
  m.ws.set_close_handler([&m](Hdl h) { m.on_closed(h); });
  m.ws.set_fail_handler([](Hdl) {});
  m.ws.set_message_handler([&m](Hdl h, WsServer::message_ptr msg) { m.on_message(h, std::move(msg)); });
  const std::string where = m.options.address.host + ":" + std::to_string(m.options.address.port);
  websocketpp::lib::error_code ec;
  m.ws.listen(m.options.address.host, std::to_string(m.options.address.port), ec);
  if (!ec) m.ws.start_accept(ec);
  if (ec) throw std::runtime_error("--live " + where + ": cannot listen: " + ec.message());
  boost::system::error_code bec;
  m.port = m.ws.get_local_endpoint(bec).port();
  if (bec) throw std::runtime_error("--live " + where + ": " + bec.message());
  spdlog::info("live: {} (Foxglove), the page at http://{}:{}/", url(), m.options.address.host, m.port);
  m.thread = std::thread([&m] {
    try {
      m.ws.run();
    } catch (const std::exception& e) {
      spdlog::error("live: the server stopped: {}", e.what());
    }
  });
}

Server::~Server() { stop(); }

std::uint16_t Server::port() const { return impl_->port; }

std::string Server::url() const {
  const auto& host = impl_->options.address.host;
  return "ws://" + (host.find(':') != std::string::npos ? "[" + host + "]" : host) + ":" + std::to_string(port()) + "/";
}

void Server::channels(const std::vector<SinkChannel>& all) {
  impl_->post([m = impl_.get(), all] {
    m->channels = all;
    for (const auto& c : all) m->held[c.id].keep = c.keep;
    const std::string text = m->advertise_text();
    for (auto& [h, c] : m->clients) m->send_text(h, text);
  });
}

void Server::message(std::uint16_t channel, std::uint64_t log_time_ns, std::string_view data) {
  impl_->post([m = impl_.get(), channel, log_time_ns, bytes = std::make_shared<const std::string>(data)] {
    m->publish(channel, log_time_ns, bytes);
  });
}

void Server::keyframe() {
  impl_->post([m = impl_.get()] {
    for (auto& [id, h] : m->held)
      if (h.keep == SinkChannel::Keep::kSinceKeyframe) h.messages.clear(), h.bytes = 0;
  });
}

void Server::step_done(std::uint64_t t_ns) {
  impl_->post([m = impl_.get(), t_ns] {
    m->now_ns = t_ns;
    const std::string frame = time_frame(t_ns);
    std::vector<Hdl> all;
    for (auto& [h, c] : m->clients) all.push_back(h);
    for (const auto& h : all)
      if (m->clients.count(h)) m->send_binary(h, frame);
  });
}

void Server::stop(const std::string& status, int grace_ms) {
  auto& m = *impl_;
  if (!m.thread.joinable()) return;
  m.post([&m, status] {
    m.stopping = true;
    websocketpp::lib::error_code ec;
    m.ws.stop_listening(ec);
    for (auto& [h, c] : m.clients) {
      m.status(h, 0, status);
      m.ws.close(h, websocketpp::close::status::normal, status, ec);
    }
    m.clients.clear();
  });
  // The clients' queues go out and their connections close; a stuck one
  // is cut by the close handshake's timeout (1 s) or the grace period.
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::milliseconds(grace_ms);
  while (m.open > 0 && std::chrono::steady_clock::now() < deadline)
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  m.ws.stop();
  m.thread.join();
}

Options Flags::options(std::string name) const {
  Options o;
  o.address = parse_address(live);
  if (!(buffer_mb > 0) || buffer_mb > 4096)
    throw std::invalid_argument("--live-buffer-mb " + std::to_string(buffer_mb) + ": must be in (0, 4096]");
  o.client_buffer_bytes = static_cast<std::size_t>(buffer_mb * (1 << 20));
  o.name = std::move(name);
  return o;
}

void Pacer::wait(std::uint32_t step) {
  if (!(rate_ > 0)) return;
  const auto now = std::chrono::steady_clock::now();
  if (!started_) {
    started_ = true, first_ = step, t0_ = now;
    return;
  }
  const auto due = t0_ + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                             std::chrono::duration<double>((step - first_) / rate_));
  if (due > now) std::this_thread::sleep_until(due);
}

bool Server::wait_for_subscriber(double timeout_s, const std::function<bool()>& give_up) {
  auto& m = *impl_;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                                                               std::chrono::duration<double>(std::max(0.0, timeout_s)));
  std::unique_lock<std::mutex> lock(m.subscribed_mutex);
  // A viewer subscribes to a channel at a time: until it has them all, or
  // for a second after its first.
  const auto settled = [&] {
    return m.subscribed_all ||
           (m.first_subscription && std::chrono::steady_clock::now() >= *m.first_subscription + std::chrono::seconds(1));
  };
  while (!settled()) {
    if (give_up && give_up()) return false;
    if (timeout_s >= 0 && std::chrono::steady_clock::now() >= deadline) return false;
    m.subscribed_cv.wait_for(lock, std::chrono::milliseconds(100));
  }
  return true;
}

Stats Server::stats() const {
  std::lock_guard<std::mutex> lock(impl_->stats_mutex);
  return impl_->stats;
}

}  // namespace cas::live
