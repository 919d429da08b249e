#include "cas/simd.hpp"

#include <atomic>

namespace cas {
namespace {
std::atomic<bool> g_vector_paths{true};

bool cpu_has_avx2() {
#if defined(CAS_AVX2_PATH)
  static const bool has = __builtin_cpu_supports("avx2");
  return has;
#else
  return false;
#endif
}
}  // namespace

bool vector_paths() { return g_vector_paths.load(std::memory_order_relaxed); }
void set_vector_paths(bool on) { g_vector_paths.store(on, std::memory_order_relaxed); }
bool avx2_paths() { return cpu_has_avx2() && vector_paths(); }

}  // namespace cas
