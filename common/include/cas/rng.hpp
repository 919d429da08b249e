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
  // Uniform in (0, 1), never 0 (for logarithms).
  double open_uniform() { return (static_cast<double>(next() >> 11) + 0.5) * 0x1.0p-53; }
  // Standard normal by the 128-layer ziggurat (Marsaglia & Tsang 2000, in
  // Doornik's 2005 form): exact in distribution, one 64-bit draw in ~98 % of
  // calls, no transcendental function on that path.
  double normal();

 private:
  static std::uint64_t rotl(std::uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }
  std::uint64_t s_[4];
};

namespace detail {
struct Ziggurat {
  static constexpr int kLayers = 128;
  static constexpr double kR = 3.442619855899;           // start of the tail
  static constexpr double kV = 9.91256303526217e-3;      // area of each layer
  double x[kLayers + 1];  // layer edges, x[0] = V / f(R)
  double r[kLayers];      // x[i + 1] / x[i]
  Ziggurat() {
    double f = std::exp(-0.5 * kR * kR);
    x[0] = kV / f;
    x[1] = kR;
    x[kLayers] = 0.0;
    for (int i = 2; i < kLayers; ++i) {
      x[i] = std::sqrt(-2.0 * std::log(kV / x[i - 1] + f));
      f = std::exp(-0.5 * x[i] * x[i]);
    }
    for (int i = 0; i < kLayers; ++i) r[i] = x[i + 1] / x[i];
  }
  static const Ziggurat& get() {
    static const Ziggurat z;
    return z;
  }
};
}  // namespace detail

inline double Rng::normal() {
  const auto& z = detail::Ziggurat::get();
  for (;;) {
    const std::uint64_t bits = next();
    const int i = static_cast<int>(bits & 127u);
    const double u = 2.0 * (static_cast<double>(bits >> 11) * 0x1.0p-53) - 1.0;
    if (std::abs(u) < z.r[i]) return u * z.x[i];
    if (i == 0) {  // the tail beyond R (Marsaglia 1964)
      double a, b;
      do {
        a = std::log(open_uniform()) / detail::Ziggurat::kR;
        b = std::log(open_uniform());
      } while (-2.0 * b < a * a);
      return u < 0 ? a - detail::Ziggurat::kR : detail::Ziggurat::kR - a;
    }
    const double xx = u * z.x[i];
    const double f0 = std::exp(-0.5 * (z.x[i] * z.x[i] - xx * xx));
    const double f1 = std::exp(-0.5 * (z.x[i + 1] * z.x[i + 1] - xx * xx));
    if (f1 + uniform() * (f0 - f1) < 1.0) return xx;
  }
}

}  // namespace cas
