// dds_sec_probe: a test participant that tries what DDS-Security must stop,
// next to a running (secure) system. Two modes:
//
//   dds_sec_probe --domain N --scenario FILE [--seed N] [--set K=V]... --security DIR --identity ID
//                 [--write TOPIC]... [--read TOPIC]... [--allowed-write TOPIC]
//     An authenticated insider (ID's certificate and permissions): every
//     --write / --read endpoint must be refused by Fast DDS; --allowed-write
//     must be created and matched by a reader of the running system (so the
//     refusals are the permissions at work, not a participant that cannot
//     talk at all). Writes nothing. Exit 0 iff all of that holds.
//     With --permissions FILE --governance FILE --permissions-ca CA, ID's own
//     permissions and governance are replaced (say, by a grant of
//     everything and a copy of the governance, both signed by another CA
//     that this participant trusts for them): the local checks then pass,
//     and the peers must refuse it. Each --unmatched-write TOPIC is created, written
//     every 100 ms for --seconds S and must never match a reader (the
//     probe first prints "participant GUIDPREFIX").
//
//   dds_sec_probe --domain N --scenario FILE [--seed N] [--set K=V]... --rogue [--seconds S]
//     A participant without security in the run's partition: reads every
//     topic of the run and writes forged final step commands and Hellos
//     until SIGTERM/SIGINT or S seconds, then prints one JSON line:
//     {"participants": P, "matched": M, "samples": K} (participants it
//     discovered, the most endpoints of others its endpoints matched at
//     once, samples of others it received; its own endpoints match each
//     other and do not count). Against a secure run M and K must be 0.
#include <algorithm>
#include <atomic>
#include <chrono>
#include <functional>
#include <iostream>
#include <memory>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include <CLI/CLI.hpp>
#include <fastdds/dds/domain/DomainParticipant.hpp>
#include <fastdds/dds/domain/DomainParticipantListener.hpp>
#include <fastdds/dds/publisher/DataWriter.hpp>
#include <fastdds/rtps/common/Guid.h>

#include "cas/config.hpp"
#include "cas/messages.hpp"
#include "cas/run_id.hpp"
#include "cas_dds/convert.hpp"
#include "cas_dds/endpoint.hpp"
#include "cas_dds/node.hpp"
#include "cas_dds/security.hpp"
#include "cas_dds/types.hpp"

namespace {

using cas_dds::Participant;

// The wire type of a topic of the system, by its name (types.hpp).
template <class F>
auto with_type_of(const std::string& topic, F&& f) {
  auto starts = [&](const char* prefix) { return topic.rfind(prefix, 0) == 0; };
  if (starts("cas_decision_map")) return f(cas_idl::DecisionMap{});
  if (starts("cas_step_command") || starts("cas_run_end")) return f(cas_idl::StepCommand{});
  if (starts("cas_transmission")) return f(cas_idl::Transmission{});
  if (starts("cas_step_status")) return f(cas_idl::StepStatus{});
  if (starts("cas_link_report")) return f(cas_idl::LinkReport{});
  if (starts("cas_channel_survey")) return f(cas_idl::ChannelSurvey{});
  if (starts("cas_hello")) return f(cas_idl::Hello{});
  throw std::invalid_argument("dds_sec_probe: no wire type known for topic '" + topic + "'");
}

const char* profile_of(const std::string& topic) {
  if (topic.rfind("cas_hello", 0) == 0) return cas_dds::profiles::kPresence;
  if (topic == cas_dds::topics::kChannelSurvey.name) return cas_dds::profiles::kLatched;
  return cas_dds::profiles::kStep;
}

// Tries to create an endpoint; the error text if Fast DDS refused, else none.
std::optional<std::string> refusal(const std::function<void()>& create) {
  try {
    create();
    return std::nullopt;
  } catch (const std::runtime_error& e) {
    return std::string(e.what());
  }
}

// Writes a default sample on each topic every 100 ms for `seconds`; the
// topics whose writer ever matched a reader.
std::vector<std::string> matched_any(const Participant& p, const std::vector<std::string>& topics, double seconds) {
  std::vector<std::function<std::size_t()>> tick;  // write once, return matched()
  std::vector<std::shared_ptr<void>> owners;
  for (const auto& t : topics)
    with_type_of(t, [&](auto sample) {
      using T = decltype(sample);
      auto w = std::make_shared<cas_dds::Writer<T>>(p, t, profile_of(t));
      owners.push_back(w);
      tick.push_back([w] {
        w->write(T{});
        return w->matched();
      });
    });
  std::vector<bool> ever(topics.size(), false);
  const auto end = std::chrono::steady_clock::now() + cas_dds::seconds_ms(seconds);
  while (!cas_dds::interrupted() && std::chrono::steady_clock::now() < end) {
    for (std::size_t i = 0; i < tick.size(); ++i) ever[i] = ever[i] || tick[i]() > 0;
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  std::vector<std::string> out;
  for (std::size_t i = 0; i < topics.size(); ++i)
    if (ever[i]) out.push_back(topics[i]);
  return out;
}

int insider(const Participant& p, const std::vector<std::string>& writes, const std::vector<std::string>& reads,
            const std::string& allowed, const std::vector<std::string>& unmatched, double seconds) {
  int failures = 0;
  auto expect_refused = [&](const std::string& what, const std::string& topic, const std::function<void()>& create) {
    if (auto why = refusal(create)) {
      std::cout << "refused " << what << " " << topic << "\n";
    } else {
      std::cout << "ALLOWED " << what << " " << topic << " (permissions should have refused it)\n";
      ++failures;
    }
  };
  for (const auto& t : writes)
    expect_refused("write", t, [&] {
      with_type_of(t, [&](auto sample) { cas_dds::Writer<decltype(sample)> w(p, t, profile_of(t)); });
    });
  for (const auto& t : reads)
    expect_refused("read", t, [&] {
      with_type_of(t, [&](auto sample) { cas_dds::Reader<decltype(sample)> r(p, t, profile_of(t)); });
    });
  if (!allowed.empty()) {
    const bool matched = with_type_of(allowed, [&](auto sample) {
      cas_dds::Writer<decltype(sample)> w(p, allowed, profile_of(allowed));
      return w.wait_for_matched(1, std::chrono::seconds(20));
    });
    std::cout << (matched ? "matched " : "NOT MATCHED ") << "write " << allowed << "\n";
    if (!matched) ++failures;
  }
  if (!unmatched.empty()) {
    // The peers name this participant by its GUID prefix when they refuse it.
    std::cout << "participant " << p.native().guid().guidPrefix << std::endl;
    const auto bad = matched_any(p, unmatched, seconds);
    for (const auto& t : unmatched)
      std::cout << (std::find(bad.begin(), bad.end(), t) == bad.end() ? "unmatched " : "MATCHED ") << "write " << t
                << "\n";
    failures += static_cast<int>(bad.size());
  }
  std::cout.flush();
  return failures == 0 ? 0 : 1;
}

// Counts the participants that discovery announced to this one.
class ParticipantCount : public eprosima::fastdds::dds::DomainParticipantListener {
 public:
  void on_participant_discovery(eprosima::fastdds::dds::DomainParticipant*,
                                eprosima::fastrtps::rtps::ParticipantDiscoveryInfo&& info) override {
    if (info.status == eprosima::fastrtps::rtps::ParticipantDiscoveryInfo::DISCOVERED_PARTICIPANT) ++count;
  }
  std::atomic<std::size_t> count{0};
};

int rogue(const Participant& p, const cas::Scenario& s, double seconds) {
  namespace dds = eprosima::fastdds::dds;
  using Handles = std::vector<dds::InstanceHandle_t>;
  ParticipantCount participants;
  // No status is routed to this listener (each endpoint keeps its own);
  // participant discovery is reported whatever the mask.
  p.native().set_listener(&participants, dds::StatusMask::none());
  const auto robots = static_cast<std::uint32_t>(s.robots.size());
  std::vector<std::string> names = {cas_dds::topics::kStepCommand.name, cas_dds::topics::kStepStatus.name,
                                    cas_dds::topics::kTransmission.name, cas_dds::topics::kRunEnd.name,
                                    cas_dds::topics::kLinkReport.name,
                                    cas_dds::topics::kChannelSurvey.name, cas_dds::topics::hello_topic("base", 0),
                                    cas_dds::topics::hello_topic("emulator", 0)};
  for (std::uint32_t i = 0; i < robots; ++i) {
    names.push_back(cas_dds::topics::decision_map_topic(i));
    names.push_back(cas_dds::topics::own_link_report_topic(i));
    names.push_back(cas_dds::topics::hello_topic("robot", i));
  }
  // Forgeries: the final command (would end the run early) and a ready Hello of robot 0.
  cas_dds::Writer<cas_idl::StepCommand> commands(p, cas_dds::topics::kStepCommand);
  cas_dds::Writer<cas_idl::Hello> hello(p, cas_dds::topics::hello_topic("robot", 0), cas_dds::profiles::kPresence);
  // This participant's own endpoints match each other: they do not count.
  Handles own = {commands.native().get_instance_handle(), hello.native().get_instance_handle()};
  auto foreign = [&](const Handles& hs) {
    std::size_t n = 0;
    for (const auto& h : hs) n += std::find(own.begin(), own.end(), h) == own.end();
    return n;
  };
  std::uint64_t samples = 0;
  std::vector<std::shared_ptr<void>> readers;  // type-erased owners
  std::vector<std::function<std::size_t()>> polls;  // each: take what arrived, return foreign matches
  for (const auto& t : names)
    with_type_of(t, [&](auto sample) {
      using T = decltype(sample);
      auto r = std::make_shared<cas_dds::Reader<T>>(p, t, profile_of(t));
      own.push_back(r->native().get_instance_handle());
      readers.push_back(r);
      polls.push_back([r, &samples, &foreign, &own] {
        T value;
        dds::SampleInfo info;
        while (r->native().take_next_sample(&value, &info) == ReturnCode_t::RETCODE_OK)
          if (info.valid_data && std::find(own.begin(), own.end(), info.publication_handle) == own.end()) ++samples;
        Handles hs;
        r->native().get_matched_publications(hs);
        return foreign(hs);
      });
    });
  polls.push_back([&] {
    std::size_t n = 0;
    for (auto* w : {&commands.native(), &hello.native()}) {
      Handles hs;
      w->get_matched_subscriptions(hs);
      n += foreign(hs);
    }
    return n;
  });
  cas_idl::Hello forged;
  forged.role("robot");
  forged.id(0);
  forged.instance_nonce(1);
  forged.ready(true);
  forged.run_id(cas::run_id(s));
  forged.protocol(cas::kProtocolVersion);
  cas::StepCommand final_cmd;
  final_cmd.step = static_cast<std::uint32_t>(s.steps + 1);
  final_cmd.final = true;
  const auto end = std::chrono::steady_clock::now() + cas_dds::seconds_ms(seconds);
  std::size_t most_matched = 0;
  while (!cas_dds::interrupted() && std::chrono::steady_clock::now() < end) {
    commands.write(cas_dds::to_wire(final_cmd));
    hello.write(forged);
    std::size_t m = 0;
    for (const auto& poll : polls) m += poll();
    most_matched = std::max(most_matched, m);
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  p.native().set_listener(nullptr);
  std::cout << "{\"participants\": " << participants.count.load() << ", \"matched\": " << most_matched
            << ", \"samples\": " << samples << "}" << std::endl;
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"dds_sec_probe: tries what DDS-Security must refuse (tests only)"};
  int domain = 0;
  std::string scenario_path, security, identity, allowed, permissions, permissions_ca, governance;
  std::optional<std::uint64_t> seed;
  std::vector<std::string> writes, reads, sets, unmatched;
  bool is_rogue = false;
  double seconds = 30;
  app.add_option("--domain", domain)->required();
  app.add_option("--scenario", scenario_path)->required();
  app.add_option("--seed", seed);
  app.add_option("--set", sets, "a scenario override, as for the nodes");
  app.add_option("--security", security, "insider: the make_pki.sh folder");
  app.add_option("--identity", identity, "insider: whose files to use (e.g. robot_1)");
  app.add_option("--write", writes, "insider: a topic it must not be allowed to write");
  app.add_option("--read", reads, "insider: a topic it must not be allowed to read");
  app.add_option("--allowed-write", allowed, "insider: a topic it may write (must match a reader)");
  app.add_option("--permissions", permissions, "insider: these permissions instead of ID's (not checked here)");
  app.add_option("--permissions-ca", permissions_ca, "insider: the CA that signed --permissions and --governance");
  app.add_option("--governance", governance, "insider: this governance instead of the folder's (not checked here)");
  app.add_option("--unmatched-write", unmatched, "insider: a topic whose writer must never match");
  app.add_flag("--rogue", is_rogue, "no security: read everything, forge commands");
  app.add_option("--seconds", seconds, "rogue: at most this long; insider: how long --unmatched-write writes");
  CLI11_PARSE(app, argc, argv);
  cas_dds::install_signal_handlers();
  try {
    if (seed) sets.push_back("seed=" + std::to_string(*seed));
    const cas::Scenario s = cas::load_scenario(scenario_path, sets);
    Participant::Options po;
    po.name = is_rogue ? "dds_sec_rogue" : identity;
    po.partition = cas_dds::run_partition(s);
    po.expected_participants = static_cast<int>(s.robots.size()) + 4;
    if (!is_rogue) {
      if (security.empty() || identity.empty()) throw std::invalid_argument("give --security and --identity, or --rogue");
      po.security = cas_dds::SecurityFiles::in_folder(security, identity, "--security");
      if (!permissions.empty()) po.security->permissions = permissions;
      if (!permissions_ca.empty()) po.security->permissions_ca = permissions_ca;
      if (!governance.empty()) po.security->governance = governance;
    }
    const Participant p(cas_dds::resolve_domain(domain), po);
    return is_rogue ? rogue(p, s, seconds) : insider(p, writes, reads, allowed, unmatched, seconds);
  } catch (const std::invalid_argument& e) {
    std::cerr << "dds_sec_probe: " << e.what() << "\n";
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "dds_sec_probe: " << e.what() << "\n";
    return 1;
  }
}
