// Reproducible randomness (DESIGN.md section 8): every draw comes from a stream
// keyed by (seed, purpose, robot, step). A stream is a pure function of its key,
// so no result depends on the order in which components run or which process
// computes what.
#pragma once

#include <cmath>
#include <cstdint>

namespace cas {

__extension__ typedef unsigned __int128 u128;

enum class Purpose : std::uint64_t {
  targets = 1,     // ground truth
  survey = 2,      // which cells the a-priori channel survey measures
  shadowing = 3,   // shadowing field white noise
  multipath = 4,   // multipath per cell
  sensing = 5,     // sensor noise v (robot, step)
  receiver = 6,    // receiver thermal noise w (robot, step)
  planner = 7,     // random-walk baseline (robot, step)
};

inline std::uint64_t splitmix64(std::uint64_t& x) {
  std::uint64_t z = (x += 0x9E3779B97F4A7C15ull);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

// xoshiro256** seeded from a hashed key; uniform and Gaussian draws are
// computed here (not by <random> distributions, whose output differs between
// standard libraries).
class Rng {
 public:
  Rng(std::uint64_t seed, Purpose purpose, std::uint64_t robot = 0, std::uint64_t step = 0) {
    std::uint64_t x = seed;
    std::uint64_t k = splitmix64(x);
    x = k ^ static_cast<std::uint64_t>(purpose);
    k = splitmix64(x);
    x = k ^ robot;
    k = splitmix64(x);
    x = k ^ step;
    for (auto& w : s_) w = splitmix64(x);
  }

  std::uint64_t next() {
    const std::uint64_t result = rotl(s_[1] * 5, 7) * 9;
    const std::uint64_t t = s_[1] << 17;
    s_[2] ^= s_[0];
    s_[3] ^= s_[1];
    s_[1] ^= s_[2];
    s_[0] ^= s_[3];
    s_[2] ^= t;
    s_[3] = rotl(s_[3], 45);
    return result;
  }
  // Uniform in [0, 1) with 53 random bits.
  double uniform() { return static_cast<double>(next() >> 11) * 0x1.0p-53; }
  // Uniform integer in [0, n), unbiased (Lemire's method with rejection).
  std::uint64_t below(std::uint64_t n) {
    for (;;) {
      const u128 m = static_cast<u128>(next()) * n;
      const std::uint64_t lo = static_cast<std::uint64_t>(m);
      if (lo >= n || lo >= (-n) % n) return static_cast<std::uint64_t>(m >> 64);
    }
  }
  // Standard normal by the Marsaglia polar method.
  double normal() {
    if (has_spare_) {
      has_spare_ = false;
      return spare_;
    }
    double u, v, s;
    do {
      u = 2.0 * uniform() - 1.0;
      v = 2.0 * uniform() - 1.0;
      s = u * u + v * v;
    } while (s >= 1.0 || s == 0.0);
    const double f = std::sqrt(-2.0 * std::log(s) / s);
    spare_ = v * f;
    has_spare_ = true;
    return u * f;
  }

 private:
  static std::uint64_t rotl(std::uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }
  std::uint64_t s_[4];
  double spare_ = 0.0;
  bool has_spare_ = false;
};

}  // namespace cas
