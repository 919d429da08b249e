#include "cas_dds/presence.hpp"

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <condition_variable>
#include <map>
#include <mutex>
#include <optional>
#include <random>
#include <stdexcept>
#include <thread>

#include <fastdds/dds/publisher/DataWriter.hpp>

#include "cas_dds/endpoint.hpp"
#include "cas_dds/types.hpp"

namespace cas_dds {

namespace dds = eprosima::fastdds::dds;

namespace {

std::uint64_t make_nonce() {
  // random_device alone may be deterministic on some platforms; mixing in the
  // pid and the clock keeps two processes started together apart.
  std::random_device rd;
  std::uint64_t n = (static_cast<std::uint64_t>(rd()) << 32) ^ rd();
  n ^= static_cast<std::uint64_t>(::getpid()) << 17;
  n ^= static_cast<std::uint64_t>(
      std::chrono::steady_clock::now().time_since_epoch().count());
  return n;
}

}  // namespace

struct Presence::State {
  // One announcing process. Several may claim the same PeerId (a duplicate);
  // the peer is alive while any of them is.
  struct Instance {
    std::uint32_t pid = 0;
    dds::InstanceHandle_t publication;  // the writer that announced it
    bool alive = false;
  };
  struct Peer {
    std::map<std::uint64_t, Instance> by_nonce;
    bool alive() const {
      for (const auto& [nonce, inst] : by_nonce) {
        if (inst.alive) return true;
      }
      return false;
    }
  };

  PeerId self;
  std::uint64_t nonce = 0;
  std::uint64_t started_ns = 0;
  PeerCallback on_change;

  mutable std::mutex mutex;
  mutable std::condition_variable cv;
  std::map<PeerId, Peer> peers;
  std::vector<PeerId> lost;
  std::string duplicate;

  // Reader callbacks; all run on Fast DDS threads.
  void on_data(dds::DataReader& reader) {
    cas_idl::Hello hello;
    dds::SampleInfo info;
    while (reader.take_next_sample(&hello, &info) == ReturnCode_t::RETCODE_OK) {
      // Invalid samples only announce instance state changes; writer loss is
      // tracked through liveliness and matching, which name the writer.
      if (!info.valid_data) continue;
      if (hello.instance_nonce() == nonce) continue;  // our own Hello, via the local reader
      PeerId id{hello.role(), hello.id()};
      std::vector<PeerId> joined;
      {
        std::lock_guard<std::mutex> lock(mutex);
        if (id == self) {
          // The newer of the two claims is the duplicate; the older one runs on.
          const bool other_is_older =
              hello.started_ns() < started_ns || (hello.started_ns() == started_ns && hello.instance_nonce() < nonce);
          if (other_is_older)
            duplicate = "another process (pid " + std::to_string(hello.pid()) + ") already runs as " + self.role +
                        " " + std::to_string(self.id) + " on this DDS domain";
        } else {
          Peer& peer = peers[id];
          const bool was_alive = peer.alive();
          Instance& inst = peer.by_nonce[hello.instance_nonce()];
          inst.pid = hello.pid();
          inst.publication = info.publication_handle;
          inst.alive = true;
          if (!was_alive) joined.push_back(id);
        }
      }
      cv.notify_all();
      notify(joined, true);
    }
  }

  // Marks the instances announced by writer `publication` alive or not and
  // reports the peers whose overall state changed.
  void set_writer_alive(const dds::InstanceHandle_t& publication, bool alive) {
    std::vector<PeerId> changed;
    {
      std::lock_guard<std::mutex> lock(mutex);
      for (auto& [id, peer] : peers) {
        const bool was_alive = peer.alive();
        for (auto& [n, inst] : peer.by_nonce) {
          if (inst.publication == publication) inst.alive = alive;
        }
        if (peer.alive() != was_alive) {
          changed.push_back(id);
          if (!alive) lost.push_back(id);
        }
      }
    }
    cv.notify_all();
    notify(changed, alive);
  }

  void notify(const std::vector<PeerId>& ids, bool joined) const {
    if (!on_change) return;
    for (const auto& id : ids) on_change(id, joined);
  }

  // Unmatched writers never come back (a new one would be another writer).
  void forget_writer(const dds::InstanceHandle_t& publication) {
    set_writer_alive(publication, false);
  }

  // Declared last, so destroyed first: no callback into this State can run
  // once its members start going away.
  std::unique_ptr<detail::ReaderImpl, detail::ReaderImplDeleter> reader;
  std::unique_ptr<Writer<cas_idl::Hello>> writer;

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

  ~State() {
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
    while (!asserter_cv.wait_for(lock, period, [&] { return asserter_stop; })) {
      writer->native().assert_liveliness();
    }
  }

};

Presence::Presence(const Participant& p, std::string role, std::uint32_t id,
                   PeerCallback on_change)
    : state_(std::make_unique<State>()) {
  State& st = *state_;
  st.self = PeerId{std::move(role), id};
  st.nonce = make_nonce();
  st.started_ns = static_cast<std::uint64_t>(
      std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::system_clock::now().time_since_epoch())
          .count());
  st.on_change = std::move(on_change);

  // The reader comes first so that our own Hello (and everyone's latched
  // history) finds it in place.
  detail::ReaderHooksErased hooks;
  hooks.on_data_available = [s = &st](dds::DataReader& r) { s->on_data(r); };
  hooks.on_liveliness_changed = [s = &st](const dds::LivelinessChangedStatus& status) {
    // A writer that missed its lease (e.g. a starved process) and then
    // asserted again counts as back.
    if (status.not_alive_count_change > 0) s->set_writer_alive(status.last_publication_handle, false);
    if (status.alive_count_change > 0) s->set_writer_alive(status.last_publication_handle, true);
  };
  hooks.on_matched = [s = &st](const dds::SubscriptionMatchedStatus& status) {
    if (status.current_count_change < 0) s->forget_writer(status.last_publication_handle);
  };
  st.reader = detail::make_reader(p, topics::kHello.name, make_type_support<cas_idl::Hello>(),
                                  topics::kHello.profile, std::move(hooks));
  st.writer = std::make_unique<Writer<cas_idl::Hello>>(p, topics::kHello);
  // A quarter of the 1 s lease of the cas_presence profile: three asserts may
  // be late (a loaded 2-core machine) before peers declare us lost.
  st.asserter = std::thread([s = &st] { s->assert_loop(std::chrono::milliseconds(250)); });

  cas_idl::Hello hello;
  hello.role(st.self.role);
  hello.id(st.self.id);
  hello.instance_nonce(st.nonce);
  hello.pid(static_cast<std::uint32_t>(::getpid()));
  hello.started_ns(st.started_ns);
  if (!st.writer->write(hello)) {
    throw std::runtime_error("cas_dds: cannot publish Hello for " + st.self.role + " " +
                             std::to_string(st.self.id));
  }
}

Presence::~Presence() = default;

std::vector<PeerId> Presence::peers() const {
  std::lock_guard<std::mutex> lock(state_->mutex);
  std::vector<PeerId> out;
  for (const auto& [id, peer] : state_->peers) {
    if (peer.alive()) out.push_back(id);
  }
  return out;
}

std::size_t Presence::count(const std::string& role) const {
  std::lock_guard<std::mutex> lock(state_->mutex);
  return static_cast<std::size_t>(
      std::count_if(state_->peers.begin(), state_->peers.end(),
                    [&](const auto& kv) { return kv.second.alive() && kv.first.role == role; }));
}

bool Presence::wait_for_count(const std::string& role, std::size_t n,
                              std::chrono::milliseconds timeout) const {
  std::unique_lock<std::mutex> lock(state_->mutex);
  return state_->cv.wait_for(lock, timeout, [&] {
    std::size_t c = 0;
    for (const auto& [id, peer] : state_->peers) c += (peer.alive() && id.role == role) ? 1 : 0;
    return c >= n;
  });
}

std::vector<PeerId> Presence::lost() const {
  std::lock_guard<std::mutex> lock(state_->mutex);
  return state_->lost;
}

std::string Presence::duplicate() const {
  std::lock_guard<std::mutex> lock(state_->mutex);
  return state_->duplicate;
}

void Presence::ensure_unique(std::chrono::milliseconds settle) const {
  std::unique_lock<std::mutex> lock(state_->mutex);
  if (state_->cv.wait_for(lock, settle, [&] { return !state_->duplicate.empty(); })) {
    throw DuplicateIdentity("duplicate identity: " + state_->duplicate);
  }
}

void Presence::throw_if_duplicate() const {
  std::lock_guard<std::mutex> lock(state_->mutex);
  if (!state_->duplicate.empty()) throw DuplicateIdentity("duplicate identity: " + state_->duplicate);
}

std::uint64_t Presence::nonce() const { return state_->nonce; }

}  // namespace cas_dds
