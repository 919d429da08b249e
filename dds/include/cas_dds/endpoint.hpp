// Typed RAII DataWriter / DataReader wrappers.
//
//   cas_dds::Writer<cas_idl::DecisionMap> w(participant, cas_dds::topics::kDecisionMap);
//   w.wait_for_matched(1, std::chrono::seconds(5));
//   w.write(sample);
//
//   cas_dds::Reader<cas_idl::LinkReport> r(participant, cas_dds::topics::kLinkReport,
//       [](const cas_idl::LinkReport& s) { /* runs on a Fast DDS thread */ });
//
// A Reader either delivers samples to a callback (called on a Fast DDS receive
// thread: keep it short, never block on DDS from inside it, never destroy the
// Reader from inside it) or, without a callback, keeps them until take().
// Writers/Readers share ownership of their Participant's entities and may be
// moved; destroying one deletes its DDS entity before its listener, so no
// callback runs after the destructor returns.
#pragma once

#include <chrono>
#include <cstddef>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <fastdds/dds/core/status/LivelinessChangedStatus.hpp>
#include <fastdds/dds/core/status/SubscriptionMatchedStatus.hpp>
#include <fastdds/dds/subscriber/DataReader.hpp>
#include <fastdds/dds/subscriber/SampleInfo.hpp>
#include <fastdds/dds/topic/TypeSupport.hpp>

#include "cas_dds/participant.hpp"
#include "cas_dds/types.hpp"

namespace eprosima::fastdds::dds {
class DataWriter;
}  // namespace eprosima::fastdds::dds

namespace cas_dds {

// Samples that this process's readers had refused by a QoS resource limit or
// lost on a keep-all topic, plus QoS mismatches, since the start. Each one is
// also logged as an error when it happens; nodes report a non-zero count.
std::uint64_t middleware_losses();

namespace detail {

class WriterImpl;
class ReaderImpl;
struct WriterImplDeleter {
  void operator()(WriterImpl* p) const;
};
struct ReaderImplDeleter {
  void operator()(ReaderImpl* p) const;
};

std::unique_ptr<WriterImpl, WriterImplDeleter> make_writer(
    const Participant& p, const std::string& topic,
    const eprosima::fastdds::dds::TypeSupport& type, const std::string& profile);
eprosima::fastdds::dds::DataWriter& native(WriterImpl& w);
bool write(WriterImpl& w, void* sample);
std::size_t matched(const WriterImpl& w);
bool wait_for_matched(const WriterImpl& w, std::size_t n, std::chrono::milliseconds timeout);
bool wait_for_acknowledgments(WriterImpl& w, std::chrono::milliseconds timeout);

// Callbacks of the reader's listener, type-erased. `on_data_available` gets the
// native reader and takes the samples itself.
struct ReaderHooksErased {
  std::function<void(eprosima::fastdds::dds::DataReader&)> on_data_available;
  std::function<void(const eprosima::fastdds::dds::LivelinessChangedStatus&)> on_liveliness_changed;
  std::function<void(const eprosima::fastdds::dds::SubscriptionMatchedStatus&)> on_matched;
};
std::unique_ptr<ReaderImpl, ReaderImplDeleter> make_reader(
    const Participant& p, const std::string& topic,
    const eprosima::fastdds::dds::TypeSupport& type, const std::string& profile,
    ReaderHooksErased hooks);
eprosima::fastdds::dds::DataReader& native(ReaderImpl& r);
std::size_t matched(const ReaderImpl& r);
bool wait_for_matched(const ReaderImpl& r, std::size_t n, std::chrono::milliseconds timeout);

}  // namespace detail

// Optional reader callbacks besides on_data (all run on Fast DDS threads).
struct ReaderHooks {
  // A matched writer lost or regained liveliness (e.g. its process was killed:
  // noticed after the liveliness lease of the profile, 1 s in loopback.xml).
  std::function<void(const eprosima::fastdds::dds::LivelinessChangedStatus&)> on_liveliness_changed;
  // A writer matched or unmatched.
  std::function<void(const eprosima::fastdds::dds::SubscriptionMatchedStatus&)> on_matched;
};

template <class T>
class Writer {
 public:
  Writer(const Participant& p, const std::string& topic, const std::string& profile)
      : impl_(detail::make_writer(p, topic, make_type_support<T>(), profile)) {}
  Writer(const Participant& p, const TopicSpec& spec) : Writer(p, spec.name, spec.profile) {}

  // False if the sample could not be queued: a reliable writer with a full
  // history waited max_blocking_time for acknowledgements in vain.
  bool write(const T& sample) {
    // DataWriter::write takes void*; it only serializes the sample.
    return detail::write(*impl_, const_cast<T*>(&sample));
  }

  std::size_t matched() const { return detail::matched(*impl_); }
  // True once at least `n` readers matched; false on timeout.
  bool wait_for_matched(std::size_t n, std::chrono::milliseconds timeout) const {
    return detail::wait_for_matched(*impl_, n, timeout);
  }
  // True once every matched reliable reader acknowledged everything written.
  bool wait_for_acknowledgments(std::chrono::milliseconds timeout) {
    return detail::wait_for_acknowledgments(*impl_, timeout);
  }
  eprosima::fastdds::dds::DataWriter& native() { return detail::native(*impl_); }

 private:
  std::unique_ptr<detail::WriterImpl, detail::WriterImplDeleter> impl_;
};

template <class T>
class Reader {
 public:
  using Callback = std::function<void(const T&)>;

  Reader(const Participant& p, const std::string& topic, const std::string& profile,
         Callback on_data = {}, ReaderHooks hooks = {})
      : impl_(detail::make_reader(p, topic, make_type_support<T>(), profile,
                                  erase(std::move(on_data), std::move(hooks)))) {}
  Reader(const Participant& p, const TopicSpec& spec, Callback on_data = {},
         ReaderHooks hooks = {})
      : Reader(p, spec.name, spec.profile, std::move(on_data), std::move(hooks)) {}

  // Takes every valid sample available now (at most `max`, 0 = no limit).
  // Only meaningful for a Reader without a callback.
  std::vector<T> take(std::size_t max = 0) {
    std::vector<T> out;
    T sample;
    eprosima::fastdds::dds::SampleInfo info;
    while ((max == 0 || out.size() < max) &&
           native().take_next_sample(&sample, &info) == ReturnCode_t::RETCODE_OK) {
      if (info.valid_data) out.push_back(std::move(sample));
    }
    return out;
  }
  // Waits up to `timeout` for one valid sample and takes it.
  std::optional<T> take_one(std::chrono::milliseconds timeout) {
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    T sample;
    eprosima::fastdds::dds::SampleInfo info;
    for (;;) {
      while (native().take_next_sample(&sample, &info) == ReturnCode_t::RETCODE_OK) {
        if (info.valid_data) return sample;
      }
      const auto left = deadline - std::chrono::steady_clock::now();
      if (left <= std::chrono::steady_clock::duration::zero()) return std::nullopt;
      wait_for_data(std::chrono::duration_cast<std::chrono::milliseconds>(left) +
                    std::chrono::milliseconds(1));
    }
  }
  // True when an unread sample is available within `timeout`.
  bool wait_for_data(std::chrono::milliseconds timeout) {
    const auto ns = std::chrono::duration_cast<std::chrono::nanoseconds>(timeout).count();
    return native().wait_for_unread_message(eprosima::fastrtps::Duration_t(
        static_cast<int32_t>(ns / 1000000000), static_cast<uint32_t>(ns % 1000000000)));
  }

  std::size_t matched() const { return detail::matched(*impl_); }
  // True once at least `n` writers matched; false on timeout.
  bool wait_for_matched(std::size_t n, std::chrono::milliseconds timeout) const {
    return detail::wait_for_matched(*impl_, n, timeout);
  }
  eprosima::fastdds::dds::DataReader& native() { return detail::native(*impl_); }

 private:
  static detail::ReaderHooksErased erase(Callback on_data, ReaderHooks hooks) {
    detail::ReaderHooksErased erased;
    if (on_data) {
      erased.on_data_available = [cb = std::move(on_data)](eprosima::fastdds::dds::DataReader& r) {
        T sample;
        eprosima::fastdds::dds::SampleInfo info;
        while (r.take_next_sample(&sample, &info) == ReturnCode_t::RETCODE_OK) {
          if (info.valid_data) cb(sample);
        }
      };
    }
    erased.on_liveliness_changed = std::move(hooks.on_liveliness_changed);
    erased.on_matched = std::move(hooks.on_matched);
    return erased;
  }

  std::unique_ptr<detail::ReaderImpl, detail::ReaderImplDeleter> impl_;
};

}  // namespace cas_dds
