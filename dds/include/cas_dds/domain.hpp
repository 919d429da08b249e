// Where a node finds its DDS domain and its XML profiles.
#pragma once

#include <optional>
#include <string>

namespace cas_dds {

// Highest domain id whose RTPS ports still fit below 65535 with the default
// port mapping (7400 + 250 * domain + offsets).
inline constexpr int kMaxDomainId = 232;

// The domain a node joins: `cli` (from --domain N) if given, else the
// environment variable CAS_DOMAIN, else 0. Throws std::invalid_argument on a
// value that is not an integer in [0, kMaxDomainId], so a typo in a launch
// script fails loudly instead of silently joining domain 0.
int resolve_domain(std::optional<int> cli);

// The XML profiles file a Participant loads: `explicit_path` if not empty,
// else $FASTRTPS_DEFAULT_PROFILES_FILE (Fast DDS's own variable, so a file set
// there is the one both we and the library read), else default_profiles_file().
std::string resolve_profiles_file(const std::string& explicit_path = {});

// The fallback used by resolve_profiles_file(): the shipped loopback.xml,
// <prefix>/share/cas/profiles/loopback.xml for an installed program, the
// source tree's dds/profiles/loopback.xml for one run from its build tree
// (cas::data_file, docs/package.md). No path is compiled in.
std::string default_profiles_file();

}  // namespace cas_dds
