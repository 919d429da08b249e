#include "cas_dds/endpoint.hpp"

#include <condition_variable>
#include <exception>
#include <iostream>
#include <mutex>
#include <stdexcept>

#include <fastdds/dds/publisher/DataWriter.hpp>
#include <fastdds/dds/publisher/DataWriterListener.hpp>
#include <fastdds/dds/publisher/Publisher.hpp>
#include <fastdds/dds/subscriber/DataReaderListener.hpp>
#include <fastdds/dds/subscriber/Subscriber.hpp>

#include <spdlog/spdlog.h>

#include <atomic>

#include "cas_dds/node.hpp"  // RateLimitedLog
#include "participant_core.hpp"

namespace cas_dds::detail {

namespace dds = eprosima::fastdds::dds;

namespace {

eprosima::fastrtps::Duration_t to_duration(std::chrono::milliseconds d) {
  const auto ms = d.count() < 0 ? 0 : d.count();
  return eprosima::fastrtps::Duration_t(static_cast<int32_t>(ms / 1000),
                                        static_cast<uint32_t>((ms % 1000) * 1000000));
}

// Matched-count bookkeeping shared by writer and reader listeners: Fast DDS
// reports matches on its own threads, waiters block on the condition variable.
class MatchCounter {
 public:
  void set(int current) {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      count_ = current < 0 ? 0 : static_cast<std::size_t>(current);
    }
    cv_.notify_all();
  }
  std::size_t get() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return count_;
  }
  bool wait_for(std::size_t n, std::chrono::milliseconds timeout) const {
    std::unique_lock<std::mutex> lock(mutex_);
    return cv_.wait_for(lock, timeout, [&] { return count_ >= n; });
  }

 private:
  mutable std::mutex mutex_;
  mutable std::condition_variable cv_;
  std::size_t count_ = 0;
};

// A user callback that throws would unwind into a Fast DDS thread and
// terminate the process with no context; report it and carry on instead.
template <class F, class... A>
void guarded(const char* what, const std::string& topic, const F& f, A&&... args) {
  if (!f) return;
  try {
    f(std::forward<A>(args)...);
  } catch (const std::exception& e) {
    std::cerr << "cas_dds: " << what << " callback on topic '" << topic
              << "' threw: " << e.what() << std::endl;
  } catch (...) {
    std::cerr << "cas_dds: " << what << " callback on topic '" << topic
              << "' threw a non-std exception" << std::endl;
  }
}

std::atomic<std::uint64_t> g_losses{0};

// The error of a writer or reader Fast DDS did not create (most often: a
// profile the XML file does not have).
std::runtime_error not_created(const char* entity, const std::string& topic, const std::string& profile,
                               const std::string& profiles_file) {
  return std::runtime_error("cas_dds: cannot create a " + std::string(entity) + " on topic '" + topic +
                            "' with profile '" + profile + "' (unknown profile in '" + profiles_file + "'?)");
}

// A sample the middleware refused or lost on a topic where nothing may be
// lost: always an error, never a hidden warning.
void report_loss(const std::string& topic, const std::string& what) {
  g_losses.fetch_add(1);
  spdlog::error("DDS lost data on topic '{}': {}", topic, what);
}

const char* rejected_reason(dds::SampleRejectedStatusKind k) {
  switch (k) {
    case dds::REJECTED_BY_INSTANCES_LIMIT: return "instances limit";
    case dds::REJECTED_BY_SAMPLES_LIMIT: return "samples limit";
    case dds::REJECTED_BY_SAMPLES_PER_INSTANCE_LIMIT: return "samples-per-instance limit";
    default: return "not rejected";
  }
}

}  // namespace

}  // namespace cas_dds::detail

namespace cas_dds {
std::uint64_t middleware_losses() { return detail::g_losses.load(); }

namespace {
std::atomic<std::uint64_t> g_decode_failures{0};
}  // namespace
std::uint64_t decode_failures() { return g_decode_failures.load(); }
void detail::count_decode_failure(const std::string& type_name) {
  // Logged at a bounded rate: a flood of junk cannot grow the log.
  static RateLimitedLog log;
  g_decode_failures.fetch_add(1);
  log.warn("dropped a sample of type " + type_name + " that does not decode (malformed CDR payload)");
}
}  // namespace cas_dds

namespace cas_dds::detail {

// ---------------------------------------------------------------------------
class WriterImpl : public dds::DataWriterListener {
 public:
  WriterImpl(const Participant& p, const std::string& topic_name, const dds::TypeSupport& type,
             const std::string& profile)
      : core_(p.core()), topic_name_(topic_name) {
    dds::Topic& topic = core_->topic(topic_name, type);
    // The listener (this) is complete before the writer exists, so an early
    // match notification finds a valid object.
    writer_ = core_->publisher->create_datawriter_with_profile(&topic, profile, this,
                                                               dds::StatusMask::all());
    if (writer_ == nullptr) throw not_created("DataWriter", topic_name, profile, core_->profiles_file);
  }

  ~WriterImpl() override {
    // Delete the entity first: after delete_datawriter returns Fast DDS makes
    // no more calls into this listener.
    core_->publisher->delete_datawriter(writer_);
  }

  void on_publication_matched(dds::DataWriter*,
                              const dds::PublicationMatchedStatus& info) override {
    matched_.set(info.current_count);
  }
  void on_offered_incompatible_qos(dds::DataWriter*, const dds::OfferedIncompatibleQosStatus& s) override {
    report_loss(topic_name_, "a reader asked for incompatible QoS (policy id " +
                                 std::to_string(s.last_policy_id) + "); it gets nothing from this writer");
  }

  std::shared_ptr<ParticipantCore> core_;
  std::string topic_name_;
  dds::DataWriter* writer_ = nullptr;
  MatchCounter matched_;
};

void WriterImplDeleter::operator()(WriterImpl* p) const { delete p; }

std::unique_ptr<WriterImpl, WriterImplDeleter> make_writer(const Participant& p,
                                                           const std::string& topic,
                                                           const dds::TypeSupport& type,
                                                           const std::string& profile) {
  return std::unique_ptr<WriterImpl, WriterImplDeleter>(new WriterImpl(p, topic, type, profile));
}

dds::DataWriter& native(WriterImpl& w) { return *w.writer_; }
bool write(WriterImpl& w, void* sample) { return w.writer_->write(sample); }
std::size_t matched(const WriterImpl& w) { return w.matched_.get(); }
bool wait_for_matched(const WriterImpl& w, std::size_t n, std::chrono::milliseconds timeout) {
  return w.matched_.wait_for(n, timeout);
}
bool wait_for_acknowledgments(WriterImpl& w, std::chrono::milliseconds timeout) {
  return w.writer_->wait_for_acknowledgments(to_duration(timeout)) == ReturnCode_t::RETCODE_OK;
}

// ---------------------------------------------------------------------------
class ReaderImpl : public dds::DataReaderListener {
 public:
  ReaderImpl(const Participant& p, const std::string& topic_name, const dds::TypeSupport& type,
             const std::string& profile, ReaderHooksErased hooks)
      : core_(p.core()), topic_name_(topic_name), hooks_(std::move(hooks)),
        // Only keep-all topics promise every sample; a latched keep-last
        // topic replaces values by design.
        must_not_lose_(profile == profiles::kStep) {
    dds::Topic& topic = core_->topic(topic_name, type);
    // Hooks are in place before the reader exists: a transient-local writer
    // may deliver its history during create_datareader itself.
    reader_ = core_->subscriber->create_datareader_with_profile(&topic, profile, this,
                                                                dds::StatusMask::all());
    if (reader_ == nullptr) throw not_created("DataReader", topic_name, profile, core_->profiles_file);
  }

  ~ReaderImpl() override {
    // As for the writer: no listener call can follow delete_datareader.
    core_->subscriber->delete_datareader(reader_);
  }

  void on_data_available(dds::DataReader* reader) override {
    guarded("data", topic_name_, hooks_.on_data_available, *reader);
  }
  void on_subscription_matched(dds::DataReader*,
                               const dds::SubscriptionMatchedStatus& info) override {
    matched_.set(info.current_count);
    guarded("matched", topic_name_, hooks_.on_matched, info);
  }
  void on_liveliness_changed(dds::DataReader*,
                             const dds::LivelinessChangedStatus& status) override {
    guarded("liveliness", topic_name_, hooks_.on_liveliness_changed, status);
  }
  void on_sample_rejected(dds::DataReader*, const dds::SampleRejectedStatus& s) override {
    report_loss(topic_name_, std::to_string(s.total_count_change) + " sample(s) rejected by the reader's " +
                                 rejected_reason(s.last_reason) + " (QoS resource limits)");
  }
  void on_sample_lost(dds::DataReader*, const dds::SampleLostStatus& s) override {
    if (must_not_lose_) report_loss(topic_name_, std::to_string(s.total_count_change) + " sample(s) lost");
  }
  void on_requested_incompatible_qos(dds::DataReader*, const dds::RequestedIncompatibleQosStatus& s) override {
    report_loss(topic_name_, "a writer offers incompatible QoS (policy id " + std::to_string(s.last_policy_id) +
                                 "); this reader gets nothing from it");
  }

  std::shared_ptr<ParticipantCore> core_;
  std::string topic_name_;
  ReaderHooksErased hooks_;
  bool must_not_lose_;
  dds::DataReader* reader_ = nullptr;
  MatchCounter matched_;
};

void ReaderImplDeleter::operator()(ReaderImpl* p) const { delete p; }

std::unique_ptr<ReaderImpl, ReaderImplDeleter> make_reader(const Participant& p,
                                                           const std::string& topic,
                                                           const dds::TypeSupport& type,
                                                           const std::string& profile,
                                                           ReaderHooksErased hooks) {
  return std::unique_ptr<ReaderImpl, ReaderImplDeleter>(
      new ReaderImpl(p, topic, type, profile, std::move(hooks)));
}

dds::DataReader& native(ReaderImpl& r) { return *r.reader_; }
std::size_t matched(const ReaderImpl& r) { return r.matched_.get(); }
bool wait_for_matched(const ReaderImpl& r, std::size_t n, std::chrono::milliseconds timeout) {
  return r.matched_.wait_for(n, timeout);
}

}  // namespace cas_dds::detail
