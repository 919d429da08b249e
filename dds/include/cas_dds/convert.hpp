// Conversions between the plain structs of cas/messages.hpp and the wire types
// of idl/cas.idl. One overload pair per message; the rvalue overloads move the
// (possibly large) vectors instead of copying them.
#pragma once

#include <cas/messages.hpp>
#include <cas_idl/cas.h>

namespace cas_dds {

cas_idl::StepCommand to_wire(const cas::StepCommand& m);
cas_idl::DecisionMap to_wire(const cas::DecisionMap& m);
cas_idl::DecisionMap to_wire(cas::DecisionMap&& m);
cas_idl::DeliveredMap to_wire(const cas::DeliveredMap& m);
cas_idl::DeliveredMap to_wire(cas::DeliveredMap&& m);
cas_idl::LinkReport to_wire(const cas::LinkReport& m);
cas_idl::Transmission to_wire(cas::Transmission&& m);
cas_idl::ChannelSurvey to_wire(const cas::ChannelSurvey& m);
cas_idl::StepStatus to_wire(const cas::StepStatus& m);

cas::StepCommand from_wire(const cas_idl::StepCommand& w);
cas::DecisionMap from_wire(const cas_idl::DecisionMap& w);
cas::DecisionMap from_wire(cas_idl::DecisionMap&& w);
cas::DeliveredMap from_wire(const cas_idl::DeliveredMap& w);
cas::DeliveredMap from_wire(cas_idl::DeliveredMap&& w);
cas::LinkReport from_wire(const cas_idl::LinkReport& w);
cas::Transmission from_wire(cas_idl::Transmission&& w);
cas::ChannelSurvey from_wire(const cas_idl::ChannelSurvey& w);
cas::StepStatus from_wire(const cas_idl::StepStatus& w);

}  // namespace cas_dds
