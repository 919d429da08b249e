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
#include <iostream>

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
  struct Peer {
    std::uint64_t nonce = 0;
    std::uint32_t pid = 0;
    dds::InstanceHandle_t publication;  // writer that announced it
    bool alive = false;
  };

  PeerId self;
  std::uint64_t nonce = 0;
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
      if (!info.valid_data) {
        // Instance disposed/unregistered (its writer went away): lost.
        if (reader.get_key_value(&hello, info.instance_handle) == ReturnCode_t::RETCODE_OK) {
          mark_lost_if([&](const PeerId& id, const Peer&) {
            return id.role == hello.role() && id.id == hello.id();
          });
        }
        continue;
      }
      PeerId id{hello.role(), hello.id()};
      if (hello.instance_nonce() == nonce) continue;  // our own Hello, via the local reader
      std::optional<PeerId> joined;
      {
        std::lock_guard<std::mutex> lock(mutex);
        if (id == self) {
          duplicate = "another process (pid " + std::to_string(hello.pid()) + ") announced " +
                      self.role + " " + std::to_string(self.id) + " on this DDS domain";
        } else {
          Peer& peer = peers[id];
          if (!peer.alive) joined = id;
          peer.nonce = hello.instance_nonce();
          peer.pid = hello.pid();
          peer.publication = info.publication_handle;
          std::cerr << "DEBUG hello " << id.role << id.id << " h=" << info.publication_handle << std::endl;
          peer.alive = true;
        }
      }
      cv.notify_all();
      if (joined && on_change) on_change(*joined, true);
    }
  }

  void on_writer_gone(const dds::InstanceHandle_t& publication) {
    mark_lost_if([&](const PeerId&, const Peer& p) { return p.publication == publication; });
  }

  // A writer that missed its liveliness lease (e.g. a starved process) and
  // then asserted it again: its peer is back without a new Hello sample.
  void on_writer_back(const dds::InstanceHandle_t& publication) {
    std::vector<PeerId> back;
    {
      std::lock_guard<std::mutex> lock(mutex);
      for (auto& [id, peer] : peers) {
        if (!peer.alive && peer.publication == publication) {
          peer.alive = true;
          back.push_back(id);
        }
      }
    }
    cv.notify_all();
    if (on_change) {
      for (const auto& id : back) on_change(id, true);
    }
  }

  // Declared last, so destroyed first: no callback into this State can run
  // once its members start going away.
  std::unique_ptr<detail::ReaderImpl, detail::ReaderImplDeleter> reader;
  std::unique_ptr<Writer<cas_idl::Hello>> writer;

  template <class Pred>
  void mark_lost_if(Pred pred) {
    std::vector<PeerId> gone;
    {
      std::lock_guard<std::mutex> lock(mutex);
      for (auto& [id, peer] : peers) {
        if (peer.alive && pred(id, peer)) {
          peer.alive = false;
          lost.push_back(id);
          gone.push_back(id);
        }
      }
    }
    cv.notify_all();
    if (on_change) {
      for (const auto& id : gone) on_change(id, false);
    }
  }
};

Presence::Presence(const Participant& p, std::string role, std::uint32_t id,
                   PeerCallback on_change)
    : state_(std::make_unique<State>()) {
  State& st = *state_;
  st.self = PeerId{std::move(role), id};
  st.nonce = make_nonce();
  st.on_change = std::move(on_change);

  // The reader comes first so that our own Hello (and everyone's latched
  // history) finds it in place.
  detail::ReaderHooksErased hooks;
  hooks.on_data_available = [s = &st](dds::DataReader& r) { s->on_data(r); };
  hooks.on_liveliness_changed = [s = &st](const dds::LivelinessChangedStatus& status) {
    std::cerr << "DEBUG liveliness alive=" << status.alive_count << " notalive=" << status.not_alive_count << " dA=" << status.alive_count_change << " dN=" << status.not_alive_count_change << " h=" << status.last_publication_handle << std::endl;
    if (status.not_alive_count_change > 0) s->on_writer_gone(status.last_publication_handle);
    if (status.alive_count_change > 0) s->on_writer_back(status.last_publication_handle);
  };
  hooks.on_matched = [s = &st](const dds::SubscriptionMatchedStatus& status) {
    if (status.current_count_change < 0) s->on_writer_gone(status.last_publication_handle);
  };
  st.reader = detail::make_reader(p, topics::kHello.name, make_type_support<cas_idl::Hello>(),
                                  topics::kHello.profile, std::move(hooks));
  st.writer = std::make_unique<Writer<cas_idl::Hello>>(p, topics::kHello);

  cas_idl::Hello hello;
  hello.role(st.self.role);
  hello.id(st.self.id);
  hello.instance_nonce(st.nonce);
  hello.pid(static_cast<std::uint32_t>(::getpid()));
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
    if (peer.alive) out.push_back(id);
  }
  return out;
}

std::size_t Presence::count(const std::string& role) const {
  std::lock_guard<std::mutex> lock(state_->mutex);
  return static_cast<std::size_t>(
      std::count_if(state_->peers.begin(), state_->peers.end(),
                    [&](const auto& kv) { return kv.second.alive && kv.first.role == role; }));
}

bool Presence::wait_for_count(const std::string& role, std::size_t n,
                              std::chrono::milliseconds timeout) const {
  std::unique_lock<std::mutex> lock(state_->mutex);
  return state_->cv.wait_for(lock, timeout, [&] {
    std::size_t c = 0;
    for (const auto& [id, peer] : state_->peers) c += (peer.alive && id.role == role) ? 1 : 0;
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
    throw std::runtime_error("cas_dds: duplicate identity: " + state_->duplicate);
  }
}

std::uint64_t Presence::nonce() const { return state_->nonce; }

}  // namespace cas_dds
