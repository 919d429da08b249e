#include "cas/run_id.hpp"

#include <cstdio>

namespace cas {

namespace {

std::uint64_t fnv1a(const std::string& text, std::uint64_t h = 0xcbf29ce484222325ULL) {
  for (const unsigned char c : text) {
    h ^= c;
    h *= 0x100000001b3ULL;
  }
  return h;
}

}  // namespace

std::string run_id(const Scenario& s) {
  const std::uint64_t h = fnv1a("\nprotocol " + std::to_string(kProtocolVersion) + "\n", fnv1a(to_yaml(s)));
  char text[17];
  std::snprintf(text, sizeof text, "%016llx", static_cast<unsigned long long>(h));
  return text;
}

}  // namespace cas
