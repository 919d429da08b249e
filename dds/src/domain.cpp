#include "cas_dds/domain.hpp"

#include <cerrno>
#include <cstdlib>
#include <stdexcept>

#include "cas/data_files.hpp"

namespace cas_dds {

namespace {

int checked_domain(long value, const std::string& origin) {
  if (value < 0 || value > kMaxDomainId) {
    throw std::invalid_argument(origin + ": DDS domain " + std::to_string(value) +
                                " out of range [0, " + std::to_string(kMaxDomainId) + "]");
  }
  return static_cast<int>(value);
}

}  // namespace

int resolve_domain(std::optional<int> cli) {
  if (cli) return checked_domain(*cli, "--domain");
  const char* env = std::getenv("CAS_DOMAIN");
  if (env == nullptr || *env == '\0') return 0;
  errno = 0;
  char* end = nullptr;
  const long value = std::strtol(env, &end, 10);
  if (errno != 0 || end == env || *end != '\0') {
    throw std::invalid_argument(std::string("CAS_DOMAIN: not an integer: '") + env + "'");
  }
  return checked_domain(value, "CAS_DOMAIN");
}

std::string default_profiles_file() {
  return cas::data_file("profiles/loopback.xml", "dds/profiles/loopback.xml").string();
}

std::string resolve_profiles_file(const std::string& explicit_path) {
  if (!explicit_path.empty()) return explicit_path;
  const char* env = std::getenv("FASTRTPS_DEFAULT_PROFILES_FILE");
  if (env != nullptr && *env != '\0') return env;
  return default_profiles_file();
}

}  // namespace cas_dds
