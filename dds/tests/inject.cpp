// dds_inject: a test publisher that injects malformed samples into a running
// system, to check that every node drops and counts them and carries on.
//   dds_inject --domain N --scenario FILE [--seed N] [--count K]
// It joins the run's partition (the run id of the scenario and seed), as a
// peer of the same run would.
// Publishes, K times each: decision maps from an unknown robot, with cells
// outside the grid and with bits that do not match the cells (to the channel
// emulator); transmissions (to the base station) with a map for a step
// outside the run, with soft values that do not match the cells, from an
// unknown robot, kept without a map, and with a map but not kept: 3 + 5 per
// round.
// With --undecodable, instead, K samples each whose CDR payload does not
// decode (a boolean byte that is neither 0 nor 1, which Fast CDR refuses with
// BadParamException): step commands (to the robots), the run's end (to the
// channel emulator), transmissions (to the base station), link reports (to
// the robots, when they share measurements) and Hellos of the base station
// (to everyone). Each node must drop and count them (cas_dds::
// decode_failures) and carry on.
#include <chrono>
#include <memory>
#include <iostream>
#include <optional>
#include <thread>
#include <vector>

#include <CLI/CLI.hpp>

#include "cas/config.hpp"
#include "cas/grid.hpp"
#include "cas_dds/convert.hpp"
#include "cas_dds/endpoint.hpp"
#include "cas_dds/node.hpp"
#include "cas_dds/types.hpp"
#include "cas/run_id.hpp"

namespace {

using eprosima::fastrtps::rtps::SerializedPayload_t;

// The generated type support of T, except that serialize() writes `value`
// at byte `at` of the payload (the byte of a boolean field).
template <class PubSub>
class CorruptByte : public PubSub {
 public:
  CorruptByte(std::uint32_t at, std::uint8_t value) : at_(at), value_(value) {}
  bool serialize(void* data, SerializedPayload_t* payload) override {
    if (!PubSub::serialize(data, payload) || at_ >= payload->length) return false;
    payload->data[at_] = value_;
    return true;
  }

 private:
  std::uint32_t at_;
  std::uint8_t value_;
};

// The offset of the boolean field that `set(sample, flag)` sets: the one
// byte in which the payloads with false and true differ.
template <class W, class Set>
std::uint32_t bool_offset(W sample, Set set) {
  typename cas_dds::TypeSupportTraits<W>::PubSubType ts;
  auto bytes = [&](bool flag) {
    set(sample, flag);
    SerializedPayload_t payload(ts.getSerializedSizeProvider(&sample)());
    if (!ts.serialize(&sample, &payload)) throw std::runtime_error("cannot serialize");
    return std::vector<std::uint8_t>(payload.data, payload.data + payload.length);
  };
  const auto a = bytes(false), b = bytes(true);
  for (std::uint32_t i = 0; i < a.size(); ++i)
    if (a[i] != b[i]) return i;
  throw std::runtime_error("no boolean byte found");
}

// A writer on `topic` whose samples are those of W with the boolean byte
// that `set` sets replaced by 2, and the sample it writes.
struct Undecodable {
  std::unique_ptr<cas_dds::detail::WriterImpl, cas_dds::detail::WriterImplDeleter> writer;
  std::shared_ptr<void> sample;
  std::size_t readers = 0;  // how many readers it must reach
};
template <class W, class Set>
Undecodable undecodable(const cas_dds::Participant& p, const std::string& topic, const char* profile, W sample,
                        Set set, std::size_t readers) {
  using PubSub = typename cas_dds::TypeSupportTraits<W>::PubSubType;
  const eprosima::fastdds::dds::TypeSupport type(new CorruptByte<PubSub>(bool_offset(sample, set), 2));
  set(sample, true);
  return {cas_dds::detail::make_writer(p, topic, type, profile), std::make_shared<W>(sample), readers};
}

// Started before the nodes: every writer waits until all the readers it
// must reach matched, then writes `count` samples, so that each node gets
// exactly `count` of each (volatile topics give a late reader nothing).
int inject_undecodable(const cas_dds::Participant& p, const cas::Scenario& s, int count) {
  const std::size_t n = s.robots.size();
  cas_idl::StepCommand cmd;
  cmd.step(1);
  cas_idl::LinkReport report;
  report.robot(0);
  report.step(1);
  cas_idl::Transmission transmission;
  transmission.report(report);
  cas_idl::Hello hello;
  hello.role("base");
  hello.run_id(cas::run_id(s));
  hello.protocol(cas::kProtocolVersion);
  hello.instance_nonce(7);
  std::vector<Undecodable> all;
  // Step commands: the robots; the run's end: the emulator; transmissions:
  // the base station; link reports on the common topic: the robots, only
  // when they share; the base station's Hello: everyone, the base station
  // itself included (it watches for duplicates).
  all.push_back(undecodable(p, cas_dds::topics::kStepCommand.name, cas_dds::topics::kStepCommand.profile, cmd,
                            [](cas_idl::StepCommand& c, bool f) { c.final(f); }, n));
  all.push_back(undecodable(p, cas_dds::topics::kRunEnd.name, cas_dds::topics::kRunEnd.profile, cmd,
                            [](cas_idl::StepCommand& c, bool f) { c.final(f); }, 1));
  all.push_back(undecodable(p, cas_dds::topics::kTransmission.name, cas_dds::topics::kTransmission.profile,
                            transmission, [](cas_idl::Transmission& t, bool f) { t.report().kept(f); }, 1));
  if (s.assessment.share_measurements)
    all.push_back(undecodable(p, cas_dds::topics::kLinkReport.name, cas_dds::topics::kLinkReport.profile, report,
                              [](cas_idl::LinkReport& r, bool f) { r.kept(f); }, n));
  all.push_back(undecodable(p, cas_dds::topics::hello_topic("base", 0), cas_dds::topics::kHello.profile, hello,
                            [](cas_idl::Hello& h, bool f) { h.ready(f); }, n + 2));
  for (const auto& u : all)
    if (!cas_dds::detail::wait_for_matched(*u.writer, u.readers, std::chrono::seconds(30))) {
      std::cerr << "dds_inject: " << cas_dds::detail::matched(*u.writer) << " of " << u.readers
                << " readers matched an undecodable writer\n";
      return 1;
    }
  for (int i = 0; i < count; ++i)
    for (auto& u : all) cas_dds::detail::write(*u.writer, u.sample.get());
  for (auto& u : all) cas_dds::detail::wait_for_acknowledgments(*u.writer, std::chrono::seconds(5));
  std::cout << "dds_inject: " << all.size() * count << " undecodable samples published\n";
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"dds_inject: publishes malformed samples (tests only)"};
  int domain = 0, count = 3;
  std::string scenario_path;
  std::optional<std::uint64_t> seed;
  app.add_option("--domain", domain)->required();
  app.add_option("--scenario", scenario_path)->required();
  app.add_option("--seed", seed);
  app.add_option("--count", count);
  bool undecodable = false;
  app.add_flag("--undecodable", undecodable, "publish samples whose payload does not decode instead");
  CLI11_PARSE(app, argc, argv);
  try {
    std::vector<std::string> sets;
    if (seed) sets.push_back("seed=" + std::to_string(*seed));
    const cas::Scenario s = cas::load_scenario(scenario_path, sets);
    const auto robots = static_cast<std::uint32_t>(s.robots.size());
    const auto steps = static_cast<std::uint32_t>(s.steps);
    const auto cells = static_cast<std::uint32_t>(cas::Grid(s.workspace).size());
    cas_dds::Participant::Options po;
    po.name = "dds_inject";
    po.partition = cas_dds::run_partition(s);
    po.expected_participants = static_cast<int>(robots) + 3;
    cas_dds::Participant p(cas_dds::resolve_domain(domain), po);
    if (undecodable) return inject_undecodable(p, s, count);
    // Robot 0's own topic: a map there from another robot is refused as
    // coming from the wrong writer, malformed ones as malformed.
    cas_dds::Writer<cas_idl::DecisionMap> maps(p, cas_dds::topics::decision_map_topic(0),
                                               cas_dds::topics::kDecisionMap.profile);
    cas_dds::Writer<cas_idl::Transmission> transmissions(p, cas_dds::topics::kTransmission);
    // Every writer waits for its reader: a volatile topic gives a reader that
    // matches later nothing, and the test counts each sample.
    if (!maps.wait_for_matched(1, std::chrono::seconds(20)) ||
        !transmissions.wait_for_matched(1, std::chrono::seconds(20))) {
      std::cerr << "dds_inject: no channel emulator / base station to inject into\n";
      return 1;
    }
    int sent = 0;
    for (int i = 0; i < count; ++i) {
      cas::DecisionMap m;
      m.robot = robots + 7;  // unknown robot
      m.step = 1;
      m.poses = {0};
      m.cells = {{0, 8}};
      m.bits = {0};
      maps.write(cas_dds::to_wire(m));
      m.robot = 0;
      m.cells = {{cells - 4, 8}};  // runs past the end of the grid
      maps.write(cas_dds::to_wire(m));
      m.cells = {{0, 8}};
      m.bits = {0, 0, 0};  // 3 bytes of bits for 8 cells
      maps.write(cas_dds::to_wire(m));
      sent += 3;

      cas::DeliveredMap d;
      d.robot = 1;
      d.step = steps + 50;  // outside the run
      d.amplitude = 1e-3;
      d.poses = {0};
      d.cells = {{0, 4}};
      d.soft = {1, 1, 1, 1};
      auto send = [&](cas::LinkReport r, std::optional<cas::DeliveredMap> map) {
        transmissions.write(cas_dds::to_wire(cas::Transmission{r, std::move(map)}));
        ++sent;
      };
      send({1, steps + 50, 0, -50.0, true}, d);
      d.step = 1;
      d.soft = {1, 1};  // 2 soft values for 4 cells
      send({1, 1, 0, -50.0, true}, d);
      send({robots + 3, 1, 0, -50.0, false}, std::nullopt);  // unknown robot
      send({1, 1, 0, -50.0, true}, std::nullopt);            // kept, but no map
      d.soft = {1, 1, 1, 1};
      send({1, 1, 0, -50.0, false}, d);                      // a map, but not kept
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    maps.wait_for_acknowledgments(std::chrono::seconds(5));
    transmissions.wait_for_acknowledgments(std::chrono::seconds(5));
    std::cout << "dds_inject: " << sent << " malformed samples published\n";
  } catch (const std::exception& e) {
    std::cerr << "dds_inject: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
