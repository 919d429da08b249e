#include "cas/channel.hpp"

#include <fftw3.h>

#include <algorithm>
#include <cmath>
#include <complex>
#include <iterator>
#include <memory>
#include <mutex>
#include <stdexcept>
#include <utility>
#include <vector>

#include <fmt/compile.h>
#include <fmt/format.h>

#include "cas/rng.hpp"

namespace cas {
namespace {

// FFTW's planner is not thread-safe; execution of distinct plans is.
std::mutex& fftw_planner_mutex() {
  static std::mutex m;
  return m;
}

struct FftwFree {
  void operator()(void* p) const { fftw_free(p); }
};
template <class T>
std::unique_ptr<T[], FftwFree> fftw_alloc(std::size_t n) {
  auto* p = static_cast<T*>(fftw_malloc(sizeof(T) * n));
  if (!p) throw std::bad_alloc();
  return std::unique_ptr<T[], FftwFree>(p);
}

// FFTW_ESTIMATE plans, kept for the process by shape: planning a 2-D
// transform costs ~15x executing it at the paper's size, and every
// simulation (a Monte Carlo study, a benchmark's iterations) draws a field of
// the same shape. A kept plan runs on new arrays through FFTW's new-array
// execute functions, which are safe to call concurrently on one plan; the
// arrays must be aligned as the planning ones were (fftw_malloc'd arrays
// are), otherwise the transform gets a plan of its own. The same plan runs
// as the planner would choose again (FFTW_ESTIMATE is deterministic per
// shape and alignment), so the numbers are unchanged.
enum class PlanKind { kDct2d, kC2r2d };
struct PlanKey {
  PlanKind kind;
  int n0, n1, alignment;
  bool operator==(const PlanKey& o) const {
    return kind == o.kind && n0 == o.n0 && n1 == o.n1 && alignment == o.alignment;
  }
};
struct PlanCache {
  static constexpr std::size_t kMaxPlans = 16;
  std::vector<std::pair<PlanKey, fftw_plan>> plans;  // guarded by fftw_planner_mutex()
  ~PlanCache() {
    for (auto& p : plans) fftw_destroy_plan(p.second);
  }
};
PlanCache& plan_cache() {
  static PlanCache c;
  return c;
}

// The kept plan for `key` (made by `make` on first use), or, with the cache
// full, a plan of the caller's own (`own`: release() destroys it).
template <class MakePlan>
fftw_plan kept_plan(const PlanKey& key, MakePlan make, bool& own) {
  std::lock_guard<std::mutex> lock(fftw_planner_mutex());
  auto& cache = plan_cache().plans;
  for (auto& p : cache)
    if (p.first == key) return own = false, p.second;
  fftw_plan plan = make();
  if (!plan) throw std::runtime_error("FFTW could not plan a transform");
  own = cache.size() >= PlanCache::kMaxPlans;
  if (!own) cache.emplace_back(key, plan);
  return plan;
}
void release(fftw_plan plan, bool own) {
  if (!own) return;
  std::lock_guard<std::mutex> lock(fftw_planner_mutex());
  fftw_destroy_plan(plan);
}

// The 2-D DCT-I (REDFT00 in both dimensions) of n0 x n1 doubles, in place.
void run_dct2d(int n0, int n1, double* buf) {
  bool own = false;
  const fftw_plan plan = kept_plan({PlanKind::kDct2d, n0, n1, fftw_alignment_of(buf)}, [&] {
    return fftw_plan_r2r_2d(n0, n1, buf, buf, FFTW_REDFT00, FFTW_REDFT00, FFTW_ESTIMATE);
  }, own);
  fftw_execute_r2r(plan, buf, buf);
  release(plan, own);
}

// The 2-D complex-to-real transform of an n0 x n1 real array (in: its
// n0 x (n1/2 + 1) half spectrum, destroyed).
void run_c2r2d(int n0, int n1, fftw_complex* in, double* out) {
  bool own = false;
  const int alignment = fftw_alignment_of(reinterpret_cast<double*>(in)) * 64 + fftw_alignment_of(out);
  const fftw_plan plan = kept_plan({PlanKind::kC2r2d, n0, n1, alignment},
                                   [&] { return fftw_plan_dft_c2r_2d(n0, n1, in, out, FFTW_ESTIMATE); }, own);
  fftw_execute_dft_c2r(plan, in, out);
  release(plan, own);
}

// Smallest even n' >= n of the form 2^a 3^b 5^c (fast FFT sizes; even so
// that the circulant's eigenvalues are a DCT-I of one quadrant).
int nice_size(int n) {
  for (int m = std::max(n, 2);; ++m) {
    if (m % 2) continue;
    int r = m;
    for (int p : {2, 3, 5})
      while (r % p == 0) r /= p;
    if (r == 1) return m;
  }
}

}  // namespace

std::vector<double> generate_shadowing(const Grid& grid, double xi_db, double beta_m, std::uint64_t seed,
                                       ShadowingStats* stats) {
  const int nx = grid.nx(), ny = grid.ny();
  std::vector<double> out(grid.size(), 0.0);
  if (xi_db == 0.0) return out;
  const double h = grid.cell_m(), var = xi_db * xi_db;
  // Circulant embedding on an mx x my torus, mx >= 2(nx - 1), grown by 25 %
  // until non-negative definite. The base is real and even, so its DFT (the
  // eigenvalues) is the 2-D DCT-I of one quadrant: (mx/2 + 1) x (my/2 + 1)
  // points instead of mx x my complex ones.
  int mx = nice_size(2 * (nx - 1)), my = nice_size(2 * (ny - 1));
  std::vector<double> quad;  // eigenvalues on the quadrant, row-major (my/2 + 1) x (mx/2 + 1)
  double clipped = 0.0;
  for (int attempt = 0;; ++attempt) {
    const int qx = mx / 2 + 1, qy = my / 2 + 1;
    auto buf = fftw_alloc<double>(static_cast<std::size_t>(qx) * qy);
    for (int j = 0; j < qy; ++j)
      for (int i = 0; i < qx; ++i)
        buf[static_cast<std::size_t>(j) * qx + i] = var * std::exp(-h * std::sqrt(double(i) * i + double(j) * j) / beta_m);
    run_dct2d(qy, qx, buf.get());
    quad.assign(buf.get(), buf.get() + static_cast<std::size_t>(qx) * qy);
    // Each quadrant eigenvalue stands for 1, 2 or 4 of the torus.
    double neg = 0.0, total = 0.0;
    for (int j = 0; j < qy; ++j)
      for (int i = 0; i < qx; ++i) {
        const double mult = ((i == 0 || i == qx - 1) ? 1.0 : 2.0) * ((j == 0 || j == qy - 1) ? 1.0 : 2.0);
        const double l = quad[static_cast<std::size_t>(j) * qx + i];
        total += mult * std::abs(l);
        if (l < 0) neg += -mult * l;
      }
    const bool exact = neg <= 1e-10 * total;
    if (exact || attempt == 6 || static_cast<std::size_t>(mx) * my > (std::size_t{1} << 26)) {
      clipped = exact ? 0.0 : neg / total;
      for (auto& l : quad) l = std::max(l, 0.0);
      break;
    }
    mx = nice_size(mx + mx / 4);
    my = nice_size(my + my / 4);
  }
  // x = F* Lambda^1/2 F w / M for white w has exactly the circulant covariance
  // (whose top-left nx x ny block is the target one). Its half spectrum
  // Z = Lambda^1/2 F w / sqrt(M) is drawn directly: independent complex
  // Gaussians of variance lambda (real and imaginary parts lambda / 2 each),
  // real where the frequency is its own conjugate, and Hermitian symmetric in
  // the columns FFTW's c2r stores once; then x = c2r(Z) / sqrt(M).
  const int hx = mx / 2 + 1, qx = mx / 2 + 1;
  const std::size_t M = static_cast<std::size_t>(mx) * my;
  auto Z = fftw_alloc<fftw_complex>(static_cast<std::size_t>(my) * hx);
  Rng rng(seed, Purpose::shadowing);
  const double inv_sqrt2 = 0.70710678118654752440;
  for (int j = 0; j < my; ++j) {
    const int jq = std::min(j, my - j);
    const bool self_j = 2 * j % my == 0;
    for (int i = 0; i < hx; ++i) {
      const double sl = std::sqrt(quad[static_cast<std::size_t>(jq) * qx + i]);
      fftw_complex& z = Z[static_cast<std::size_t>(j) * hx + i];
      const bool column_once = i == 0 || 2 * i == mx;  // columns FFTW keeps without their conjugate
      if (column_once && self_j) {
        z[0] = sl * rng.normal(), z[1] = 0.0;
      } else if (column_once && j > my / 2) {
        const fftw_complex& c = Z[static_cast<std::size_t>(my - j) * hx + i];
        z[0] = c[0], z[1] = -c[1];
      } else {
        z[0] = sl * inv_sqrt2 * rng.normal();
        z[1] = sl * inv_sqrt2 * rng.normal();
      }
    }
  }
  quad = {};
  auto x = fftw_alloc<double>(M);
  run_c2r2d(my, mx, Z.get(), x.get());
  const double scale = 1.0 / std::sqrt(static_cast<double>(M));
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i)
      out[static_cast<std::size_t>(j) * nx + i] = scale * x[static_cast<std::size_t>(j) * mx + i];
  if (stats) *stats = {mx, my, clipped};
  return out;
}

ChannelField::ChannelField(const Scenario& s, const Grid& grid) {
  const PathLoss pl{s.base_station.position_m, s.channel.min_distance_m};
  path_loss_db_.resize(grid.size());
  for (Cell c = 0; c < grid.size(); ++c) path_loss_db_[c] = pl.trend_db(grid.centre(c), s.channel.K_db, s.channel.n_pl);
  shadowing_db_ = generate_shadowing(grid, s.channel.xi_db, s.channel.beta_m, s.seed, &stats_);
  multipath_db_.resize(grid.size());
  Rng rng(s.seed, Purpose::multipath);
  for (auto& v : multipath_db_) v = s.channel.omega_db * rng.normal();
}

std::string channel_field_csv(const Grid& grid, const ChannelField& f) {
  std::string out = "x_m,y_m,path_loss_db,shadowing_db,multipath_db,power_db\n";
  out.reserve(grid.size() * 96);
  for (Cell c = 0; c < grid.size(); ++c) {
    const auto p = grid.centre(c);
    // A compiled format (the same text as fmt::format's), appended in place.
    fmt::format_to(std::back_inserter(out), FMT_COMPILE("{},{},{},{},{},{}\n"), p[0], p[1], f.path_loss_db()[c],
                   f.shadowing_db()[c], f.multipath_db()[c], f.power_db(c));
  }
  return out;
}

std::vector<Cell> survey_cells(const Grid& grid, double fraction, std::uint64_t seed) {
  const std::size_t n = grid.size();
  const std::size_t k = std::min<std::size_t>(n, static_cast<std::size_t>(std::llround(fraction * n)));
  std::vector<Cell> out;
  out.reserve(k);
  std::vector<bool> taken(n, false);
  Rng rng(seed, Purpose::survey);
  // Rejection sampling: k << n in practice; fall back to a shuffle when dense.
  if (k * 2 <= n) {
    while (out.size() < k) {
      const Cell c = static_cast<Cell>(rng.below(n));
      if (!taken[c]) {
        taken[c] = true;
        out.push_back(c);
      }
    }
  } else {
    std::vector<Cell> all(n);
    for (std::size_t i = 0; i < n; ++i) all[i] = static_cast<Cell>(i);
    for (std::size_t i = 0; i < k; ++i) std::swap(all[i], all[i + rng.below(n - i)]);
    out.assign(all.begin(), all.begin() + static_cast<std::ptrdiff_t>(k));
  }
  return out;
}

}  // namespace cas
