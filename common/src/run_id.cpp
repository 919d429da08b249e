#include "cas/run_id.hpp"

#include <cstdio>

namespace cas {

std::uint64_t fnv1a64(const std::string& text, std::uint64_t h) {
  for (const unsigned char c : text) {
    h ^= c;
    h *= 0x100000001b3ULL;
  }
  return h;
}

std::string hex64(std::uint64_t h) {
  char text[17];
  std::snprintf(text, sizeof text, "%016llx", static_cast<unsigned long long>(h));
  return text;
}

std::string run_id(const Scenario& s) {
  return hex64(fnv1a64("\nprotocol " + std::to_string(kProtocolVersion) + "\n", fnv1a64(to_yaml(s))));
}

namespace {
// `name` as a YAML scalar: plain when that reads back as the same text, else
// single-quoted (a quote doubled).
std::string yaml_name(const std::string& n) {
  bool plain = !n.empty() && n != "null" && n != "Null" && n != "NULL" &&
               ((n[0] >= 'a' && n[0] <= 'z') || (n[0] >= 'A' && n[0] <= 'Z') || n[0] == '_');
  for (const char c : n)
    plain = plain && ((c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '.' ||
                      c == '_' || c == '-');
  if (plain) return n;
  std::string q = "'";
  for (const char c : n) q += c == '\'' ? std::string("''") : std::string(1, c);
  return q + "'";
}
}  // namespace

std::string resolved_yaml(const Scenario& s) { return "name: " + yaml_name(s.name) + "\n" + to_yaml(s); }

std::string scenario_hash(const Scenario& s) { return hex64(fnv1a64(resolved_yaml(s))); }

}  // namespace cas
