#include "cas/channel.hpp"

#include <fftw3.h>

#include <algorithm>
#include <cmath>
#include <complex>
#include <memory>
#include <mutex>
#include <stdexcept>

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
using ComplexBuffer = std::unique_ptr<fftw_complex[], FftwFree>;

ComplexBuffer alloc_complex(std::size_t n) {
  auto* p = static_cast<fftw_complex*>(fftw_malloc(sizeof(fftw_complex) * n));
  if (!p) throw std::bad_alloc();
  return ComplexBuffer(p);
}

void fft_in_place(fftw_complex* data, int nx, int ny) {
  fftw_plan plan;
  {
    std::lock_guard<std::mutex> lock(fftw_planner_mutex());
    plan = fftw_plan_dft_2d(ny, nx, data, data, FFTW_FORWARD, FFTW_ESTIMATE);
  }
  if (!plan) throw std::runtime_error("FFTW could not plan a transform");
  fftw_execute(plan);
  std::lock_guard<std::mutex> lock(fftw_planner_mutex());
  fftw_destroy_plan(plan);
}

// Smallest n' >= n of the form 2^a 3^b 5^c (fast FFT sizes).
int nice_size(int n) {
  for (int m = std::max(n, 1);; ++m) {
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
  // Minimal embedding 2(n - 1), grown by 25 % until non-negative definite.
  int mx = nice_size(std::max(2 * (nx - 1), 1)), my = nice_size(std::max(2 * (ny - 1), 1));
  std::vector<double> lambda;
  double clipped = 0.0;
  for (int attempt = 0;; ++attempt) {
    const std::size_t m = static_cast<std::size_t>(mx) * my;
    auto buf = alloc_complex(m);
    for (int j = 0; j < my; ++j) {
      const double dy = std::min(j, my - j) * h;
      for (int i = 0; i < mx; ++i) {
        const double dx = std::min(i, mx - i) * h;
        buf[static_cast<std::size_t>(j) * mx + i][0] = var * std::exp(-std::sqrt(dx * dx + dy * dy) / beta_m);
        buf[static_cast<std::size_t>(j) * mx + i][1] = 0.0;
      }
    }
    fft_in_place(buf.get(), mx, my);
    lambda.resize(m);
    double neg = 0.0, total = 0.0, lmax = 0.0;
    for (std::size_t k = 0; k < m; ++k) {
      lambda[k] = buf[k][0];
      lmax = std::max(lmax, lambda[k]);
      total += std::abs(lambda[k]);
      if (lambda[k] < 0) neg += -lambda[k];
    }
    const bool exact = neg <= 1e-10 * total;
    if (exact || attempt == 6 || m > (std::size_t{1} << 26)) {
      clipped = exact ? 0.0 : neg / total;
      for (auto& l : lambda) l = std::max(l, 0.0);
      break;
    }
    mx = nice_size(mx + mx / 4);
    my = nice_size(my + my / 4);
  }
  // y = F diag(sqrt(lambda / M)) eps, eps complex with unit-variance real and
  // imaginary parts: Re y has exactly the circulant covariance (the top-left
  // nx x ny block of which is the target covariance).
  const std::size_t m = static_cast<std::size_t>(mx) * my;
  auto buf = alloc_complex(m);
  Rng rng(seed, Purpose::shadowing);
  for (std::size_t k = 0; k < m; ++k) {
    const double s = std::sqrt(lambda[k] / static_cast<double>(m));
    buf[k][0] = s * rng.normal();
    buf[k][1] = s * rng.normal();
  }
  lambda = {};
  fft_in_place(buf.get(), mx, my);
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i)
      out[static_cast<std::size_t>(j) * nx + i] = buf[static_cast<std::size_t>(j) * mx + i][0];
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
    out += fmt::format("{},{},{},{},{},{}\n", p[0], p[1], f.path_loss_db()[c], f.shadowing_db()[c], f.multipath_db()[c],
                       f.power_db(c));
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
