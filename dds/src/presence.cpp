#include "cas_dds/presence.hpp"

#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <map>
#include <mutex>
#include <random>
#include <stdexcept>
#include <thread>

#include <fastdds/dds/domain/DomainParticipant.hpp>
#include <fastdds/dds/publisher/DataWriter.hpp>

#include "cas/run_id.hpp"
#include "cas_dds/endpoint.hpp"
#include "cas_dds/types.hpp"

namespace cas_dds {

namespace dds = eprosima::fastdds::dds;
using Clock = std::chrono::steady_clock;

namespace {

std::uint64_t make_nonce() {
  // random_device alone may be deterministic on some platforms; mixing in the
  // pid and the clock keeps two processes started together apart.
  std::random_device rd;
  std::uint64_t n = (static_cast<std::uint64_t>(rd()) << 32) ^ rd();
  n ^= static_cast<std::uint64_t>(::getpid()) << 17;
  n ^= static_cast<std::uint64_t>(Clock::now().time_since_epoch().count());
  return n == 0 ? 1 : n;
}

}  // namespace

struct Presence::State_ {
  // One process announcing a peer's identity (a restart makes a second one).
  struct Incarnation {
    dds::InstanceHandle_t publication;  // its Hello writer
    std::uint64_t started_ns = 0;
    std::uint32_t pid = 0;
    bool alive = false;
    bool ready = false;
    bool finished = false;  // it said goodbye (sticky: it stays said when the process goes)
    Clock::time_point down_since{};  // when `alive` last became false
  };
  struct Peer {
    std::map<std::uint64_t, Incarnation> by_nonce;
    std::uint64_t current = 0;  // nonce of the incarnation that counts (0: none)
    std::uint32_t incarnations = 0;
  };

  PeerId self;
  std::uint64_t nonce = 0;
  std::uint64_t started_ns = 0;
  std::string run_id;
  Clock::duration grace;
  PeerCallback on_change;
  Clock::time_point created = Clock::now();

  mutable std::mutex mutex;
  mutable std::condition_variable cv;
  std::map<PeerId, Peer> peers;  // the watched ones
  std::string duplicate;

  // The incarnation that counts: among the live ones the oldest (of two live
  // processes with one identity the older runs on and the newer refuses),
  // else the most recently started (a restarted peer that died again).
  static std::uint64_t pick_current(const Peer& p) {
    std::uint64_t best = 0;
    const Incarnation* b = nullptr;
    for (const auto& [n, inc] : p.by_nonce) {
      if (!inc.alive) continue;
      if (b == nullptr || inc.started_ns < b->started_ns) b = &inc, best = n;
    }
    if (b != nullptr) return best;
    for (const auto& [n, inc] : p.by_nonce) {
      if (b == nullptr || inc.started_ns > b->started_ns) b = &inc, best = n;
    }
    return best;
  }

  // Re-derives the current incarnation after a change; returns the peer's
  // liveliness transitions to report (true: joined).
  void refresh(Peer& p, const PeerId& id, bool was_alive, std::vector<std::pair<PeerId, bool>>& events) {
    const std::uint64_t cur = pick_current(p);
    if (cur != p.current && cur != 0) {
      // A switch to a later process is a restart; a switch back to an older
      // one is a duplicate resolved (the incumbent's Hello came second).
      if (p.current == 0 || p.by_nonce[cur].started_ns > p.by_nonce[p.current].started_ns) ++p.incarnations;
      p.current = cur;
    }
    const bool alive = p.current != 0 && p.by_nonce[p.current].alive;
    if (alive != was_alive) events.emplace_back(id, alive);
  }

  static bool alive_now(const Peer& p) {
    if (p.current == 0) return false;
    auto it = p.by_nonce.find(p.current);
    return it != p.by_nonce.end() && it->second.alive;
  }

  State state_of(const Peer& p, Clock::time_point now) const {
    if (p.current == 0) return State::unseen;
    const Incarnation& inc = p.by_nonce.at(p.current);
    if (inc.alive) return inc.ready ? State::ready : State::starting;
    return now - inc.down_since < grace ? State::lapsed : State::lost;
  }

  void notify(const std::vector<std::pair<PeerId, bool>>& events) const {
    cv.notify_all();
    if (!on_change) return;
    for (const auto& [id, joined] : events) on_change(id, joined);
  }

  // Samples of the topic of `expected`. Runs on a Fast DDS thread.
  void on_data(dds::DataReader& reader, const PeerId& expected) {
    cas_idl::Hello hello;
    dds::SampleInfo info;
    while (reader.take_next_sample(&hello, &info) == ReturnCode_t::RETCODE_OK) {
      // Invalid samples only announce instance state changes; writer loss is
      // tracked through liveliness and matching, which name the writer.
      if (!info.valid_data) continue;
      if (hello.instance_nonce() == nonce) continue;  // our own Hello, via our own reader
      std::vector<std::pair<PeerId, bool>> events;
      {
        std::lock_guard<std::mutex> lock(mutex);
        // A Hello must name the identity of its topic, carry our run id and
        // protocol and a non-zero nonce; anything else is noise or forgery.
        if (hello.role() != expected.role || hello.id() != expected.id || hello.run_id() != run_id ||
            hello.protocol() != cas::kProtocolVersion || hello.instance_nonce() == 0)
          continue;
        if (expected == self) {
          // The newer of the two claims is the duplicate; the older one runs on.
          const bool other_is_older = hello.started_ns() < started_ns ||
                                      (hello.started_ns() == started_ns && hello.instance_nonce() < nonce);
          if (other_is_older && duplicate.empty())
            duplicate = "another process (pid " + std::to_string(hello.pid()) + ") already runs as " +
                        self.to_string() + " in this run on this DDS domain";
        } else {
          auto it = peers.find(expected);
          if (it == peers.end()) continue;
          Peer& peer = it->second;
          const bool was_alive = alive_now(peer);
          Incarnation& inc = peer.by_nonce[hello.instance_nonce()];
          inc.publication = info.publication_handle;
          inc.started_ns = hello.started_ns();
          inc.pid = hello.pid();
          inc.alive = true;
          inc.ready = hello.ready();
          inc.finished = inc.finished || hello.finished();
          refresh(peer, expected, was_alive, events);
        }
      }
      notify(events);
    }
  }

  // The writer `publication` lost (alive = false) or regained liveliness.
  void set_writer_alive(const dds::InstanceHandle_t& publication, bool alive) {
    std::vector<std::pair<PeerId, bool>> events;
    {
      std::lock_guard<std::mutex> lock(mutex);
      for (auto& [id, peer] : peers) {
        const bool was_alive = alive_now(peer);
        bool touched = false;
        for (auto& [n, inc] : peer.by_nonce) {
          if (inc.publication != publication || inc.alive == alive) continue;
          inc.alive = alive;
          if (!alive) inc.down_since = Clock::now();
          touched = true;
        }
        if (touched) refresh(peer, id, was_alive, events);
      }
    }
    notify(events);
  }

  // Liveliness bookkeeping of this node's own assertions.
  std::atomic<std::int64_t> longest_gap_ms{0};
  std::atomic<std::int64_t> last_assert_ns{0};  // steady clock; 0: not started

  // Declared last, so destroyed first: no callback into this State_ can run
  // once its members start going away.
  std::vector<std::unique_ptr<detail::ReaderImpl, detail::ReaderImplDeleter>> readers;
  std::unique_ptr<Writer<cas_idl::Hello>> writer;
  cas_idl::Hello hello;  // what this node announces (guarded by writer_mutex)
  std::mutex writer_mutex;

  // Asserts the Hello writer's MANUAL_BY_TOPIC liveliness. Why not AUTOMATIC:
  // Fast DDS 2.9 keeps every AUTOMATIC writer alive as long as any remote
  // participant asserts AUTOMATIC liveliness (eProsima/Fast-DDS#4373, fixed
  // in 2.10.4+/2.13), so a killed peer would only be noticed when its
  // participant lease ends. Per-writer manual liveliness has no such sharing,
  // and it also catches a process that hangs without dying.
  std::mutex asserter_mutex;
  std::condition_variable asserter_cv;
  bool asserter_stop = false;
  std::thread asserter;

  ~State_() {
    // Before any member goes: the thread uses `writer`.
    {
      std::lock_guard<std::mutex> lock(asserter_mutex);
      asserter_stop = true;
    }
    asserter_cv.notify_all();
    if (asserter.joinable()) asserter.join();
  }

  void assert_loop(std::chrono::milliseconds period) {
    std::unique_lock<std::mutex> lock(asserter_mutex);
    auto last = Clock::now();
    while (!asserter_cv.wait_for(lock, period, [&] { return asserter_stop; })) {
      writer->native().assert_liveliness();
      const auto now = Clock::now();
      const auto gap = std::chrono::duration_cast<std::chrono::milliseconds>(now - last).count();
      if (gap > longest_gap_ms.load()) longest_gap_ms.store(gap);
      last = now;
      last_assert_ns.store(now.time_since_epoch().count());
    }
  }

  void publish() {
    std::lock_guard<std::mutex> lock(writer_mutex);
    if (!writer->write(hello)) {
      throw std::runtime_error("cas_dds: cannot publish the Hello of " + self.to_string());
    }
  }
};

Presence::Presence(const Participant& p, PeerId self, std::vector<PeerId> watched, Options options,
                   PeerCallback on_change)
    : state_(std::make_unique<State_>()) {
  State_& st = *state_;
  st.self = std::move(self);
  st.nonce = make_nonce();
  st.started_ns = static_cast<std::uint64_t>(
      std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::system_clock::now().time_since_epoch())
          .count());
  st.run_id = options.run_id;
  st.grace = options.grace;
  st.on_change = std::move(on_change);
  for (const auto& w : watched)
    if (!(w == st.self)) st.peers[w];

  auto make = [&](const PeerId& who) {
    detail::ReaderHooksErased hooks;
    hooks.on_data_available = [s = &st, who](dds::DataReader& r) { s->on_data(r, who); };
    hooks.on_liveliness_changed = [s = &st](const dds::LivelinessChangedStatus& status) {
      // A writer that missed its lease (e.g. a starved process) and then
      // asserted again counts as back.
      if (status.not_alive_count_change > 0) s->set_writer_alive(status.last_publication_handle, false);
      if (status.alive_count_change > 0) s->set_writer_alive(status.last_publication_handle, true);
    };
    hooks.on_matched = [s = &st](const dds::SubscriptionMatchedStatus& status) {
      if (status.current_count_change < 0) s->set_writer_alive(status.last_publication_handle, false);
    };
    st.readers.push_back(detail::make_reader(p, topics::hello_topic(who.role, who.id),
                                             make_type_support<cas_idl::Hello>(), topics::kHello.profile,
                                             std::move(hooks)));
  };
  // The readers come first so that our own Hello (and everyone's latched
  // history) finds them in place. Our own topic's reader finds duplicates.
  make(st.self);
  for (const auto& [who, peer] : st.peers) make(who);
  st.writer = std::make_unique<Writer<cas_idl::Hello>>(p, topics::hello_topic(st.self.role, st.self.id),
                                                       topics::kHello.profile);
  st.hello.role(st.self.role);
  st.hello.id(st.self.id);
  st.hello.instance_nonce(st.nonce);
  st.hello.pid(static_cast<std::uint32_t>(::getpid()));
  st.hello.started_ns(st.started_ns);
  st.hello.ready(false);
  st.hello.run_id(st.run_id);
  st.hello.protocol(cas::kProtocolVersion);
  st.hello.finished(false);
  if (p.native().is_enabled()) start();
}

void Presence::start() {
  State_& st = *state_;
  if (st.asserter.joinable()) return;
  {
    std::lock_guard<std::mutex> lock(st.mutex);
    st.created = Clock::now();
  }
  st.publish();
  st.last_assert_ns.store(Clock::now().time_since_epoch().count());
  // A quarter of the 1 s lease of the cas_presence profile: three asserts may
  // be late (a loaded 2-core machine) before peers see a lapse, and a lapse
  // only counts as a loss after the grace time.
  st.asserter = std::thread([s = &st] { s->assert_loop(std::chrono::milliseconds(250)); });
}

Presence::~Presence() = default;

void Presence::set_ready() {
  {
    std::lock_guard<std::mutex> lock(state_->writer_mutex);
    state_->hello.ready(true);
  }
  state_->publish();
}

bool Presence::set_finished(std::chrono::milliseconds timeout) {
  {
    std::lock_guard<std::mutex> lock(state_->writer_mutex);
    state_->hello.ready(true);
    state_->hello.finished(true);
  }
  state_->publish();
  return state_->writer->wait_for_acknowledgments(timeout);
}

bool Presence::finished(const PeerId& peer) const {
  std::lock_guard<std::mutex> lock(state_->mutex);
  auto it = state_->peers.find(peer);
  if (it == state_->peers.end()) throw std::logic_error("cas_dds: " + peer.to_string() + " is not watched");
  const auto& p = it->second;
  return p.current != 0 && p.by_nonce.at(p.current).finished;
}

PeerView Presence::view(const PeerId& peer) const {
  std::lock_guard<std::mutex> lock(state_->mutex);
  auto it = state_->peers.find(peer);
  if (it == state_->peers.end()) throw std::logic_error("cas_dds: " + peer.to_string() + " is not watched");
  const auto& p = it->second;
  PeerView v;
  v.state = state_->state_of(p, Clock::now());
  v.incarnations = p.incarnations;
  v.finished = p.current != 0 && p.by_nonce.at(p.current).finished;
  return v;
}

PeerTable Presence::table() const {
  PeerTable out;
  std::vector<PeerId> ids;
  {
    std::lock_guard<std::mutex> lock(state_->mutex);
    for (const auto& [id, peer] : state_->peers) ids.push_back(id);
  }
  for (const auto& id : ids) out[id] = view(id);
  return out;
}

std::chrono::milliseconds Presence::since_start() const {
  std::lock_guard<std::mutex> lock(state_->mutex);
  return std::chrono::duration_cast<std::chrono::milliseconds>(Clock::now() - state_->created);
}

Presence::State Presence::state(const PeerId& peer) const {
  std::lock_guard<std::mutex> lock(state_->mutex);
  auto it = state_->peers.find(peer);
  if (it == state_->peers.end()) throw std::logic_error("cas_dds: " + peer.to_string() + " is not watched");
  return state_->state_of(it->second, Clock::now());
}

std::vector<PeerId> Presence::in_state(State s) const {
  std::lock_guard<std::mutex> lock(state_->mutex);
  const auto now = Clock::now();
  std::vector<PeerId> out;
  for (const auto& [id, peer] : state_->peers)
    if (state_->state_of(peer, now) == s) out.push_back(id);
  return out;
}

std::string Presence::not_ready_description() const {
  std::lock_guard<std::mutex> lock(state_->mutex);
  const auto now = Clock::now();
  // Robots first in id order, then the singletons, as a user reads a team.
  std::vector<std::pair<PeerId, State>> missing;
  for (const auto& [id, peer] : state_->peers) {
    const State s = state_->state_of(peer, now);
    if (s != State::ready) missing.emplace_back(id, s);
  }
  std::stable_partition(missing.begin(), missing.end(), [](const auto& m) { return m.first.role == "robot"; });
  std::string out;
  for (const auto& [id, s] : missing)
    out += (out.empty() ? "" : ", ") + id.to_string() + " (" + to_string(s) + ")";
  return out;
}

std::uint32_t Presence::incarnations(const PeerId& peer) const {
  std::lock_guard<std::mutex> lock(state_->mutex);
  auto it = state_->peers.find(peer);
  return it == state_->peers.end() ? 0 : it->second.incarnations;
}

std::string Presence::duplicate() const {
  std::lock_guard<std::mutex> lock(state_->mutex);
  return state_->duplicate;
}

void Presence::ensure_unique(std::chrono::milliseconds settle) const {
  std::unique_lock<std::mutex> lock(state_->mutex);
  // A duplicate's Hello comes through the same discovery as the peers did:
  // listen at least `settle` since this presence started, and, where finding
  // the peers took longer (a loaded machine), until then (up to 5 s).
  const auto found_peers = Clock::now() - state_->created;
  const auto wait = std::max<Clock::duration>(settle, std::min<Clock::duration>(found_peers, std::chrono::seconds(5)));
  if (state_->cv.wait_until(lock, state_->created + wait, [&] { return !state_->duplicate.empty(); })) {
    throw DuplicateIdentity("duplicate identity: " + state_->duplicate);
  }
}

void Presence::throw_if_duplicate() const {
  std::lock_guard<std::mutex> lock(state_->mutex);
  if (!state_->duplicate.empty()) throw DuplicateIdentity("duplicate identity: " + state_->duplicate);
}

std::chrono::milliseconds Presence::longest_assert_gap() const {
  return std::chrono::milliseconds(state_->longest_gap_ms.load());
}

std::chrono::milliseconds Presence::since_last_assert() const {
  const auto last = state_->last_assert_ns.load();
  if (last == 0) return std::chrono::milliseconds(0);
  return std::chrono::duration_cast<std::chrono::milliseconds>(Clock::now().time_since_epoch() -
                                                               Clock::duration(last));
}

std::uint64_t Presence::nonce() const { return state_->nonce; }

}  // namespace cas_dds
