#include "cas_dds/convert.hpp"

#include <type_traits>
#include <utility>

namespace cas_dds {

namespace {

// The wire and plain element types must agree exactly, or a vector move would
// silently become a converting copy (or fail to compile far from here).
static_assert(std::is_same_v<decltype(cas::DecisionMap::bits),
                             std::remove_reference_t<decltype(cas_idl::DecisionMap().bits())>>);
static_assert(std::is_same_v<decltype(cas::DeliveredMap::soft),
                             std::remove_reference_t<decltype(cas_idl::DeliveredMap().soft())>>);
static_assert(std::is_same_v<decltype(cas::DecisionMap::poses),
                             std::remove_reference_t<decltype(cas_idl::DecisionMap().poses())>>);

std::vector<cas_idl::CellRun> runs_to_wire(const std::vector<cas::CellRun>& runs) {
  std::vector<cas_idl::CellRun> out(runs.size());
  for (std::size_t i = 0; i < runs.size(); ++i) {
    out[i].start(runs[i].start);
    out[i].length(runs[i].length);
  }
  return out;
}

std::vector<cas::CellRun> runs_from_wire(const std::vector<cas_idl::CellRun>& runs) {
  std::vector<cas::CellRun> out(runs.size());
  for (std::size_t i = 0; i < runs.size(); ++i) {
    out[i].start = runs[i].start();
    out[i].length = runs[i].length();
  }
  return out;
}

// Forwards a member reference `v` of an object passed as `Owner&&`: moves it
// when the owner is an rvalue. Needed for the generated classes, whose
// accessors return lvalue references even on rvalue objects.
template <class Owner, class V>
decltype(auto) forward_member(V& v) {
  if constexpr (std::is_lvalue_reference_v<Owner>) {
    return static_cast<V&>(v);
  } else {
    return static_cast<V&&>(v);
  }
}

// Shared field copy for const& and && overloads: `M` is the plain struct
// (possibly an rvalue); vector members are moved out of rvalues.
template <class M>
cas_idl::DecisionMap decision_to_wire(M&& m) {
  cas_idl::DecisionMap w;
  w.robot(m.robot);
  w.step(m.step);
  w.poses(std::forward<M>(m).poses);
  w.cells(runs_to_wire(m.cells));
  w.bits(std::forward<M>(m).bits);
  return w;
}

template <class W>
cas::DecisionMap decision_from_wire(W&& w) {
  cas::DecisionMap m;
  m.robot = w.robot();
  m.step = w.step();
  m.poses = forward_member<W>(w.poses());
  m.cells = runs_from_wire(w.cells());
  m.bits = forward_member<W>(w.bits());
  return m;
}

template <class M>
cas_idl::DeliveredMap delivered_to_wire(M&& m) {
  cas_idl::DeliveredMap w;
  w.robot(m.robot);
  w.step(m.step);
  w.amplitude(m.amplitude);
  w.poses(std::forward<M>(m).poses);
  w.cells(runs_to_wire(m.cells));
  w.soft(std::forward<M>(m).soft);
  return w;
}

template <class W>
cas::DeliveredMap delivered_from_wire(W&& w) {
  cas::DeliveredMap m;
  m.robot = w.robot();
  m.step = w.step();
  m.amplitude = w.amplitude();
  m.poses = forward_member<W>(w.poses());
  m.cells = runs_from_wire(w.cells());
  m.soft = forward_member<W>(w.soft());
  return m;
}

}  // namespace

cas_idl::StepCommand to_wire(const cas::StepCommand& m) {
  cas_idl::StepCommand w;
  w.step(m.step);
  w.reported_robots(m.reported_robots);
  w.final(m.final);
  w.lost_robots(m.lost_robots);
  return w;
}

cas_idl::DecisionMap to_wire(const cas::DecisionMap& m) { return decision_to_wire(m); }
cas_idl::DecisionMap to_wire(cas::DecisionMap&& m) { return decision_to_wire(std::move(m)); }
cas_idl::DeliveredMap to_wire(const cas::DeliveredMap& m) { return delivered_to_wire(m); }
cas_idl::DeliveredMap to_wire(cas::DeliveredMap&& m) { return delivered_to_wire(std::move(m)); }

cas_idl::LinkReport to_wire(const cas::LinkReport& m) {
  cas_idl::LinkReport w;
  w.robot(m.robot);
  w.step(m.step);
  w.cell(m.cell);
  w.power_db(m.power_db);
  w.kept(m.kept);
  return w;
}

cas_idl::Transmission to_wire(cas::Transmission&& m) {
  cas_idl::Transmission w;
  w.report(to_wire(m.report));
  if (m.delivered) w.delivered().push_back(delivered_to_wire(std::move(*m.delivered)));
  return w;
}

cas_idl::ChannelSurvey to_wire(const cas::ChannelSurvey& m) {
  cas_idl::ChannelSurvey w;
  w.cells(m.cells);
  w.power_db(m.power_db);
  return w;
}

cas_idl::StepStatus to_wire(const cas::StepStatus& m) {
  cas_idl::StepStatus w;
  w.step(m.step);
  w.error_bound(m.error_bound);
  w.empirical_error(m.empirical_error);
  w.robots_connected(m.robots_connected);
  w.lost_robots(m.lost_robots);
  return w;
}

cas::StepCommand from_wire(const cas_idl::StepCommand& w) {
  cas::StepCommand m;
  m.step = w.step();
  m.reported_robots = w.reported_robots();
  m.final = w.final();
  m.lost_robots = w.lost_robots();
  return m;
}

cas::DecisionMap from_wire(const cas_idl::DecisionMap& w) { return decision_from_wire(w); }
cas::DecisionMap from_wire(cas_idl::DecisionMap&& w) { return decision_from_wire(std::move(w)); }
cas::DeliveredMap from_wire(const cas_idl::DeliveredMap& w) { return delivered_from_wire(w); }
cas::DeliveredMap from_wire(cas_idl::DeliveredMap&& w) {
  return delivered_from_wire(std::move(w));
}

cas::LinkReport from_wire(const cas_idl::LinkReport& w) {
  cas::LinkReport m;
  m.robot = w.robot();
  m.step = w.step();
  m.cell = w.cell();
  m.power_db = w.power_db();
  m.kept = w.kept();
  return m;
}

cas::Transmission from_wire(cas_idl::Transmission&& w) {
  cas::Transmission m;
  m.report = from_wire(w.report());
  // More than one map is malformed; the first stands for them all, and
  // cas::validate refuses it when the report says not kept.
  if (!w.delivered().empty()) m.delivered = delivered_from_wire(std::move(w.delivered().front()));
  return m;
}

cas::ChannelSurvey from_wire(const cas_idl::ChannelSurvey& w) {
  cas::ChannelSurvey m;
  m.cells = w.cells();
  m.power_db = w.power_db();
  return m;
}

cas::StepStatus from_wire(const cas_idl::StepStatus& w) {
  cas::StepStatus m;
  m.step = w.step();
  m.error_bound = w.error_bound();
  m.empirical_error = w.empirical_error();
  m.robots_connected = w.robots_connected();
  m.lost_robots = w.lost_robots();
  return m;
}

}  // namespace cas_dds
