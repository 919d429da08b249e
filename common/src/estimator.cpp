#include "cas/estimator.hpp"

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <stdexcept>
#include <string>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#include "cas/simd.hpp"

namespace cas {
namespace {
constexpr int kMaxNeighbours = 32;
constexpr double kLogitNuMax = 9.21;  // nu in [1e-4, 1 - 1e-4]

double sigmoid(double x) { return 1.0 / (1.0 + std::exp(-x)); }
}  // namespace

std::vector<std::string> known_estimators() { return {"ml", "variogram"}; }

VecchiaReml::VecchiaReml(int neighbours, double cell_m, double width_m, double height_m)
    : m_(neighbours), cell_m_(cell_m) {
  if (neighbours < 1 || neighbours > kMaxNeighbours)
    throw std::invalid_argument("VecchiaReml: neighbours must be in 1.." + std::to_string(kMaxNeighbours));
  if (!(cell_m > 0) || !(width_m > 0) || !(height_m > 0))
    throw std::invalid_argument("VecchiaReml: cell and extent must be positive");
  // About 4 cells per bucket side, at most 256 x 256 buckets.
  const double bucket_m = std::max({4 * cell_m, width_m / 256, height_m / 256});
  buckets_ = PointBuckets(bucket_m, std::max(1, static_cast<int>(std::ceil(width_m / bucket_m))),
                          std::max(1, static_cast<int>(std::ceil(height_m / bucket_m))));
}

void VecchiaReml::add(const Point2& p, double y, double g) {
  if (!std::isfinite(y) || !std::isfinite(g)) throw std::invalid_argument("VecchiaReml: non-finite sample");
  const std::size_t i = pos_.size();
  pos_.push_back(p);
  y_.push_back(y);
  g_.push_back(g);
  // The conditioning set: the m nearest of the samples bucketed so far (all
  // earlier ones).
  std::vector<std::uint32_t> ids;
  buckets_.nearest(p, static_cast<std::size_t>(m_), pos_, ids);
  ids.push_back(static_cast<std::uint32_t>(i));
  id_start_.push_back(static_cast<std::uint32_t>(block_ids_.size()));
  dist_start_.push_back(static_cast<std::uint32_t>(block_dist_.size()));
  block_ids_.insert(block_ids_.end(), ids.begin(), ids.end());
  for (std::size_t r = 1; r < ids.size(); ++r)
    for (std::size_t c = 0; c < r; ++c) {
      const Point2 &a = pos_[ids[r]], &b = pos_[ids[c]];
      const double d = std::hypot(a[0] - b[0], a[1] - b[1]);
      block_dist_.push_back(d);
      std::uint64_t bits;
      std::memcpy(&bits, &d, sizeof bits);
      const auto [it, fresh] = dist_lookup_.try_emplace(bits, static_cast<std::uint32_t>(dist_values_.size()));
      if (fresh) dist_values_.push_back(d);
      dist_index_.push_back(it->second);
    }
  buckets_.add(static_cast<std::uint32_t>(i), p);
  xmin_ = std::min(xmin_, p[0]), xmax_ = std::max(xmax_, p[0]);
  ymin_ = std::min(ymin_, p[1]), ymax_ = std::max(ymax_, p[1]);
}

double VecchiaReml::extent() const {
  if (prior_extent_m_ > 0) return std::max(prior_extent_m_, 4 * cell_m_);
  return std::max(std::hypot(xmax_ - xmin_, ymax_ - ymin_), 4 * cell_m_);
}

void VecchiaReml::set_variance_prior(double dof0, double scale_db) {
  if (!(dof0 >= 0) || (dof0 > 0 && !(scale_db > 0)))
    throw std::invalid_argument("VecchiaReml: the sill prior needs dof >= 0 and, with dof > 0, a positive scale");
  prior_dof_ = dof0, prior_scale2_ = scale_db * scale_db;
}

double VecchiaReml::log_beta_min() const { return std::log(0.25 * cell_m_); }
double VecchiaReml::log_beta_max() const { return std::log(4 * extent()); }

double VecchiaReml::log_prior(double log_beta, double logit_nu) const {
  const double D = extent();
  const double mu = 0.5 * (std::log(cell_m_) + std::log(D)), sd = std::log(D / cell_m_) / 4;
  const double zb = (log_beta - mu) / sd;
  // Beta(2, 2) on nu, as a density of logit nu: nu^2 (1 - nu)^2 (the Jacobian
  // nu (1 - nu) included); log nu = -log1p(e^-x), log(1 - nu) = -log1p(e^x).
  const double log_nu = -std::log1p(std::exp(-logit_nu)), log_1m_nu = -std::log1p(std::exp(logit_nu));
  return -0.5 * zb * zb + 2 * log_nu + 2 * log_1m_nu;
}

#if defined(__SSE2__)
void VecchiaReml::block_pair(std::size_t i, int n, double (&w)[2][4]) const {
  // Lane 0 is sample i, lane 1 sample i + 1; both blocks have n members.
  __m128d L[(kMaxNeighbours + 1) * (kMaxNeighbours + 1)];
  __m128d z0[kMaxNeighbours + 1], z1[kMaxNeighbours + 1], z2[kMaxNeighbours + 1];
  __m128d diag[kMaxNeighbours + 1], inv_diag[kMaxNeighbours + 1];
  const std::uint32_t* idx_a = &block_ids_[id_start_[i]];
  const std::uint32_t* idx_b = &block_ids_[id_start_[i + 1]];
  const double* cr_a = &corr_[dist_start_[i]];
  const double* cr_b = &corr_[dist_start_[i + 1]];
  const __m128d one = _mm_set1_pd(1.0), floor = _mm_set1_pd(1e-12);
  for (int r = 0; r < n; ++r) {
    __m128d* Lr = &L[r * n];
    for (int c = 0; c < r; ++c) {
      const __m128d* Lc = &L[c * n];
      __m128d v = _mm_set_pd(*cr_b++, *cr_a++);
      for (int t = 0; t < c; ++t) v = _mm_sub_pd(v, _mm_mul_pd(Lr[t], Lc[t]));
      Lr[c] = _mm_mul_pd(v, inv_diag[c]);
    }
    __m128d v = one;
    for (int t = 0; t < r; ++t) v = _mm_sub_pd(v, _mm_mul_pd(Lr[t], Lr[t]));
    v = _mm_max_pd(v, floor);  // v > 1e-12 ? v : 1e-12 (NaN too), as the scalar clamp
    diag[r] = v;
    inv_diag[r] = _mm_div_pd(one, _mm_sqrt_pd(v));
  }
  for (int r = 0; r < n; ++r) {
    const std::uint32_t a = idx_a[r], b = idx_b[r];
    const __m128d* Lr = &L[r * n];
    __m128d v0 = one, v1 = _mm_set_pd(g_[b], g_[a]), v2 = _mm_set_pd(y_[b], y_[a]);
    for (int t = 0; t < r; ++t) {
      const __m128d l = Lr[t];
      v0 = _mm_sub_pd(v0, _mm_mul_pd(l, z0[t]));
      v1 = _mm_sub_pd(v1, _mm_mul_pd(l, z1[t]));
      v2 = _mm_sub_pd(v2, _mm_mul_pd(l, z2[t]));
    }
    z0[r] = _mm_mul_pd(v0, inv_diag[r]), z1[r] = _mm_mul_pd(v1, inv_diag[r]), z2[r] = _mm_mul_pd(v2, inv_diag[r]);
  }
  const int k = n - 1;
  double t[2];
  _mm_storeu_pd(t, z0[k]), w[0][0] = t[0], w[1][0] = t[1];
  _mm_storeu_pd(t, z1[k]), w[0][1] = t[0], w[1][1] = t[1];
  _mm_storeu_pd(t, z2[k]), w[0][2] = t[0], w[1][2] = t[1];
  _mm_storeu_pd(t, diag[k]), w[0][3] = t[0], w[1][3] = t[1];
}
#endif

#if defined(CAS_AVX2_PATH)
namespace {
// Four lanes' values at offset e of their own arrays.
__attribute__((target("avx2"))) inline __m256d lanes4(const double* const* p, int e) {
  return _mm256_set_pd(p[3][e], p[2][e], p[1][e], p[0][e]);
}
}  // namespace

__attribute__((target("avx2"))) void VecchiaReml::block_octet(std::size_t i, int n, double (&w)[8][4]) const {
  // Lane l of set A is sample i + l, of set B sample i + 4 + l. The factor's
  // lower triangle is packed (row r from r (r + 1) / 2); every lane does the
  // scalar loop's IEEE operations in its order (no fused multiply-add;
  // max(v, 1e-12) is the scalar clamp, NaN included).
  struct Pair {
    __m256d a, b;
  };
  Pair L[(kMaxNeighbours + 1) * (kMaxNeighbours + 2) / 2];
  Pair z0[kMaxNeighbours + 1], z1[kMaxNeighbours + 1], z2[kMaxNeighbours + 1];
  Pair diag[kMaxNeighbours + 1], inv_diag[kMaxNeighbours + 1];
  const double* cr[8];
  const std::uint32_t* idx[8];
  for (int l = 0; l < 8; ++l) cr[l] = &corr_[dist_start_[i + l]], idx[l] = &block_ids_[id_start_[i + l]];
  const __m256d one = _mm256_set1_pd(1.0), floor = _mm256_set1_pd(1e-12);
  int e = 0;  // the correlation's index in each block's lower triangle
  for (int r = 0; r < n; ++r) {
    Pair* Lr = &L[r * (r + 1) / 2];
    for (int c = 0; c < r; ++c, ++e) {
      const Pair* Lc = &L[c * (c + 1) / 2];
      __m256d va = lanes4(cr, e), vb = lanes4(cr + 4, e);
      for (int t = 0; t < c; ++t) {
        va = _mm256_sub_pd(va, _mm256_mul_pd(Lr[t].a, Lc[t].a));
        vb = _mm256_sub_pd(vb, _mm256_mul_pd(Lr[t].b, Lc[t].b));
      }
      Lr[c] = {_mm256_mul_pd(va, inv_diag[c].a), _mm256_mul_pd(vb, inv_diag[c].b)};
    }
    __m256d va = one, vb = one;
    for (int t = 0; t < r; ++t) {
      va = _mm256_sub_pd(va, _mm256_mul_pd(Lr[t].a, Lr[t].a));
      vb = _mm256_sub_pd(vb, _mm256_mul_pd(Lr[t].b, Lr[t].b));
    }
    va = _mm256_max_pd(va, floor), vb = _mm256_max_pd(vb, floor);
    diag[r] = {va, vb};
    inv_diag[r] = {_mm256_div_pd(one, _mm256_sqrt_pd(va)), _mm256_div_pd(one, _mm256_sqrt_pd(vb))};
  }
  for (int r = 0; r < n; ++r) {
    const Pair* Lr = &L[r * (r + 1) / 2];
    double g[8], y[8];
    for (int l = 0; l < 8; ++l) g[l] = g_[idx[l][r]], y[l] = y_[idx[l][r]];
    __m256d a0 = one, a1 = _mm256_loadu_pd(g), a2 = _mm256_loadu_pd(y);
    __m256d b0 = one, b1 = _mm256_loadu_pd(g + 4), b2 = _mm256_loadu_pd(y + 4);
    for (int t = 0; t < r; ++t) {
      const __m256d la = Lr[t].a, lb = Lr[t].b;
      a0 = _mm256_sub_pd(a0, _mm256_mul_pd(la, z0[t].a)), b0 = _mm256_sub_pd(b0, _mm256_mul_pd(lb, z0[t].b));
      a1 = _mm256_sub_pd(a1, _mm256_mul_pd(la, z1[t].a)), b1 = _mm256_sub_pd(b1, _mm256_mul_pd(lb, z1[t].b));
      a2 = _mm256_sub_pd(a2, _mm256_mul_pd(la, z2[t].a)), b2 = _mm256_sub_pd(b2, _mm256_mul_pd(lb, z2[t].b));
    }
    const Pair& inv = inv_diag[r];
    z0[r] = {_mm256_mul_pd(a0, inv.a), _mm256_mul_pd(b0, inv.b)};
    z1[r] = {_mm256_mul_pd(a1, inv.a), _mm256_mul_pd(b1, inv.b)};
    z2[r] = {_mm256_mul_pd(a2, inv.a), _mm256_mul_pd(b2, inv.b)};
  }
  const int k = n - 1;
  const Pair* out[4] = {&z0[k], &z1[k], &z2[k], &diag[k]};
  for (int j = 0; j < 4; ++j) {
    double t[8];
    _mm256_storeu_pd(t, out[j]->a), _mm256_storeu_pd(t + 4, out[j]->b);
    for (int l = 0; l < 8; ++l) w[l][j] = t[l];
  }
}
#endif

VecchiaReml::Eval VecchiaReml::evaluate(double log_beta, double logit_nu) const {
  const std::size_t N = y_.size();
  const double inv_beta = std::exp(-log_beta), nu = sigmoid(logit_nu), c1 = 1.0 - nu;
  double a00 = 0, a01 = 0, a11 = 0, b0 = 0, b1 = 0, q = 0, sum_log_d = 0;
  double L[(kMaxNeighbours + 1) * (kMaxNeighbours + 1)];
  double z[3][kMaxNeighbours + 1], diag[kMaxNeighbours + 1], inv_diag[kMaxNeighbours + 1];
  double prod_d = 1.0;
  // Every correlation of every block at once (a vectorised exp), c1 e^(-d /
  // beta). The exponentials of the last two betas are kept: the optimiser's
  // differences in the nugget fraction leave beta as it was, and then only
  // the factor c1 changes (the same products, bit for bit). Samples only
  // join, so a kept beta's exponentials stay valid for the distances they
  // cover, and a refit at the last optimum's beta computes only the new
  // samples' ones. Eigen's vectorised exp does pairs of elements from the
  // (16-byte aligned) start and the scalar exp for an odd last element,
  // whose value may differ in the last bit: the extension starts at the
  // even index at or below the kept count, so each element is computed by
  // the path a computation from scratch would take.
  const auto nd = static_cast<Eigen::Index>(block_dist_.size());
  ExpCache* hit = nullptr;
  for (ExpCache& e : exp_cache_)
    if (e.log_beta == log_beta && e.values.size() <= block_dist_.size()) hit = &e;
  std::size_t from = block_dist_.size();  // nothing to compute
  if (!hit) {
    hit = &exp_cache_[exp_cache_[0].last_use <= exp_cache_[1].last_use ? 0 : 1];
    hit->log_beta = log_beta;
    from = 0;
  } else if (hit->values.size() < block_dist_.size()) {
    from = hit->values.size() & ~std::size_t{1};
  }
  if (from < block_dist_.size()) {
    const std::size_t n = block_dist_.size();
    hit->values.resize(n);
    if (2 * dist_values_.size() < n - from) {
      // Few distinct distances (samples on grid cells): each exponentiated
      // once, in Eigen's pairs (the count padded to even), and looked up.
      // Element e of a computation from scratch is that same pair value for
      // e below n rounded down to even; an odd last one is the scalar exp.
      const std::size_t D = dist_values_.size(), padded = (D + 1) & ~std::size_t{1};
      dist_arg_.assign(dist_values_.begin(), dist_values_.end());
      dist_arg_.resize(padded, 0.0);
      dist_exp_.resize(padded);
      const auto P = static_cast<Eigen::Index>(padded);
      Eigen::Map<Eigen::ArrayXd>(dist_exp_.data(), P) = (-inv_beta * Eigen::Map<const Eigen::ArrayXd>(dist_arg_.data(), P)).exp();
      const std::size_t paired = n & ~std::size_t{1};
      for (std::size_t e = from; e < paired; ++e) hit->values[e] = dist_exp_[dist_index_[e]];
      if (paired < n) hit->values[n - 1] = std::exp(-inv_beta * block_dist_[n - 1]);
    } else {
      const auto m = static_cast<Eigen::Index>(n - from);
      const Eigen::Map<const Eigen::ArrayXd> d(block_dist_.data() + from, m);
      Eigen::Map<Eigen::ArrayXd>(hit->values.data() + from, m) = (-inv_beta * d).exp();
    }
  }
  hit->last_use = ++exp_clock_;
  corr_.resize(block_dist_.size());
  Eigen::Map<Eigen::ArrayXd>(corr_.data(), nd) = c1 * Eigen::Map<const Eigen::ArrayXd>(hit->values.data(), nd);
  // Sample i's whitened values w_i(1), w_i(g), w_i(y) and conditional
  // variance d_i, from the Cholesky factor of its block; accumulated in the
  // order of i.
  auto block_size = [&](std::size_t i) {
    return static_cast<int>((i + 1 < N ? id_start_[i + 1] : block_ids_.size()) - id_start_[i]);
  };
  auto accumulate = [&](std::size_t i, double w0, double w1, double w2, double d) {
    a00 += w0 * w0, a01 += w0 * w1, a11 += w1 * w1, b0 += w0 * w2, b1 += w1 * w2, q += w2 * w2;
    prod_d *= d;  // d_i in [1e-12, 1]: one log per 16 samples
    if ((i & 15) == 15) sum_log_d += std::log(prod_d), prod_d = 1.0;
  };
#if defined(CAS_AVX2_PATH)
  const bool avx2 = avx2_paths();
#endif
#if defined(__SSE2__)
  const bool sse2 = vector_paths();
#endif
  for (std::size_t i = 0; i < N;) {
    const int n = block_size(i), k = n - 1;
#if defined(CAS_AVX2_PATH)
    if (avx2 && i + 8 <= N && block_size(i + 7) == n) {
      bool same = true;
      for (std::size_t l = 1; l < 7 && same; ++l) same = block_size(i + l) == n;
      if (same) {
        // Eight samples with blocks of one size: the same doubles as the
        // scalar loop below, each in its lane.
        double w[8][4];
        block_octet(i, n, w);
        for (std::size_t l = 0; l < 8; ++l) accumulate(i + l, w[l][0], w[l][1], w[l][2], w[l][3]);
        i += 8;
        continue;
      }
    }
#endif
#if defined(__SSE2__)
    if (sse2 && i + 1 < N && block_size(i + 1) == n) {
      // Two samples with blocks of one size at once, one per SSE2 lane: the
      // same IEEE operations in the same order as the scalar loop below
      // (max(v, 1e-12) is its clamp, NaN included), so the same doubles.
      double w[2][4];
      block_pair(i, n, w);
      accumulate(i, w[0][0], w[0][1], w[0][2], w[0][3]);
      accumulate(i + 1, w[1][0], w[1][1], w[1][2], w[1][3]);
      i += 2;
      continue;
    }
#endif
    const std::uint32_t* idx = &block_ids_[id_start_[i]];
    const double* cr = &corr_[dist_start_[i]];
    // Lower Cholesky factor of the correlation block of [N(i), i] (with the
    // reciprocals of its diagonal: multiplications, not divisions, inside).
    for (int r = 0; r < n; ++r) {
      double* Lr = &L[r * n];
      for (int c = 0; c < r; ++c) {
        const double* Lc = &L[c * n];
        double v = *cr++;
        for (int t = 0; t < c; ++t) v -= Lr[t] * Lc[t];
        Lr[c] = v * inv_diag[c];
      }
      double v = 1.0;
      for (int t = 0; t < r; ++t) v -= Lr[t] * Lr[t];
      if (!(v > 1e-12)) v = 1e-12;  // coincident samples with nu -> 0
      diag[r] = v;
      inv_diag[r] = 1.0 / std::sqrt(v);
    }
    // Forward substitution of the block's 1, g and y: the last entries are
    // the whitened values w_i(1), w_i(g), w_i(y).
    for (int r = 0; r < n; ++r) {
      const std::uint32_t id = idx[r];
      const double* Lr = &L[r * n];
      double v0 = 1.0, v1 = g_[id], v2 = y_[id];
      for (int t = 0; t < r; ++t) {
        const double l = Lr[t];
        v0 -= l * z[0][t], v1 -= l * z[1][t], v2 -= l * z[2][t];
      }
      z[0][r] = v0 * inv_diag[r], z[1][r] = v1 * inv_diag[r], z[2][r] = v2 * inv_diag[r];
    }
    accumulate(i, z[0][k], z[1][k], z[2][k], diag[k]);
    ++i;
  }
  sum_log_d += std::log(prod_d);
  Eval e{};
  e.a00 = a00, e.a01 = a01, e.a11 = a11;
  const double det = a00 * a11 - a01 * a01;
  double rss, logdet_a;
  if (det > 1e-12 * std::max(1e-300, a00 * a11)) {
    e.K = (a11 * b0 - a01 * b1) / det, e.n = (a00 * b1 - a01 * b0) / det;
    rss = q - (e.K * b0 + e.n * b1);
    logdet_a = std::log(det);
  } else {  // one distance only: K alone
    e.K = b0 / a00, e.n = 0;
    rss = q - e.K * b0;
    logdet_a = std::log(a00);
  }
  // s2 integrated out under its prior (flat on log s2 without one): with
  // dof = N - 2 + dof0 and s2 = (dof0 s0^2 + RSS) / dof the marginal is
  // -dof / 2 log(dof s2) + ..., written as the profile's form (the same
  // function of beta and nu up to a constant; without a prior, the profile
  // itself).
  const double dof = static_cast<double>(N) - 2.0 + prior_dof_;
  e.dof = dof;
  e.s2 = (prior_dof_ * prior_scale2_ + std::max(rss, 1e-300)) / dof;
  e.reml = -0.5 * (dof * std::log(e.s2) + sum_log_d + logdet_a + dof);
  e.objective = -(e.reml + log_prior(log_beta, logit_nu));
  return e;
}

CovarianceEstimate VecchiaReml::fit(const std::optional<CovarianceEstimate>& start) {
  if (y_.size() < 4) throw std::invalid_argument("VecchiaReml: need at least 4 samples, got " + std::to_string(y_.size()));
  const double lo0 = log_beta_min(), hi0 = log_beta_max();
  int evals = 0;
  auto clampx = [&](double& x0, double& x1) {
    x0 = std::clamp(x0, lo0, hi0);
    x1 = std::clamp(x1, -kLogitNuMax, kLogitNuMax);
  };
  // The evaluation at the current point (x0, x1) is kept: it is the fit's
  // result, so it is not computed a second time at the end.
  Eval last{}, best{};
  bool have_best = false;
  auto F = [&](double x0, double x1) {
    ++evals;
    last = evaluate(x0, x1);
    return last.objective;
  };
  double x0, x1, f;
  if (start && start->beta_m > 0 && start->xi_db > 0 && start->omega_db > 0) {
    x0 = std::log(start->beta_m);
    x1 = std::log(start->omega_db * start->omega_db) - std::log(start->xi_db * start->xi_db);
    clampx(x0, x1);
    f = F(x0, x1);
    best = last, have_best = true;
  } else {
    // A coarse scan (3 ranges x 2 nugget fractions, 0.12 and 0.5) picks the start.
    f = std::numeric_limits<double>::infinity();
    x0 = x1 = 0;
    for (int a = 0; a < 3; ++a)
      for (int b = 0; b < 2; ++b) {
        const double u0 = lo0 + (hi0 - lo0) * (a + 0.5) / 3, u1 = -2.0 + 2.0 * b;
        const double v = F(u0, u1);
        if (v < f) f = v, x0 = u0, x1 = u1, best = last, have_best = true;
      }
  }
  // Newton on the two log-scale parameters, derivatives by central differences
  // (h = 0.02: the objective is smooth on this scale), backtracking, and a
  // step of at most 1.5 (a factor 4.5 in beta or in the nugget's odds). A
  // warm start reuses the last fit's Hessian, scaled by the sample count (the
  // information grows with it), so an iteration costs a gradient (2
  // evaluations) and a step; it is recomputed when that step fails.
  constexpr double h = 0.02;
  double h00 = 0, h01 = 0, h11 = 0;
  bool have_h = false;
  if (start && start->h00 > 0 && start->h11 > 0 && start->samples > 0) {
    const double scale = static_cast<double>(y_.size()) / static_cast<double>(start->samples);
    h00 = start->h00 * scale, h01 = start->h01 * scale, h11 = start->h11 * scale;
    have_h = h00 * h11 - h01 * h01 > 1e-12 * h00 * h11;
  }
  for (int it = 0; it < 25; ++it) {
    const bool fresh = !have_h;
    double g0, g1, fp0, f0p, fm0 = 0, f0m = 0;
    fp0 = F(x0 + h, x1), f0p = F(x0, x1 + h);
    if (fresh) {
      fm0 = F(x0 - h, x1), f0m = F(x0, x1 - h);
      g0 = (fp0 - fm0) / (2 * h), g1 = (f0p - f0m) / (2 * h);
    } else {
      // With a Hessian at hand, forward differences corrected by its diagonal
      // (error O(h^2), as the central ones): two evaluations, not four.
      g0 = (fp0 - f) / h - 0.5 * h * h00, g1 = (f0p - f) / h - 0.5 * h * h11;
    }
    if (fresh) {
      const double fpp = F(x0 + h, x1 + h), fmm = F(x0 - h, x1 - h);
      h00 = (fp0 - 2 * f + fm0) / (h * h), h11 = (f0p - 2 * f + f0m) / (h * h);
      h01 = (fpp + fmm - fp0 - fm0 - f0p - f0m + 2 * f) / (2 * h * h);
    }
    double s0, s1;
    const double det = h00 * h11 - h01 * h01;
    const bool convex = h00 > 0 && h11 > 0 && det > 1e-12 * h00 * h11;
    if (convex) {
      s0 = -(h11 * g0 - h01 * g1) / det, s1 = -(h00 * g1 - h01 * g0) / det;
    } else {  // not convex here: a scaled gradient step
      s0 = -g0 / std::max(std::abs(h00), 1.0), s1 = -g1 / std::max(std::abs(h11), 1.0);
    }
    have_h = convex;
    // Converged: the Newton step is below the finite-difference resolution.
    if (convex && std::hypot(s0, s1) < 2e-3) break;
    const double len = std::hypot(s0, s1);
    if (len > 1.5) s0 *= 1.5 / len, s1 *= 1.5 / len;
    bool moved = false, converged = false;
    for (int k = 0; k < 8; ++k) {
      double y0 = x0 + s0, y1 = x1 + s1;
      clampx(y0, y1);
      const double fy = F(y0, y1);
      if (fy < f) {
        // A step below 0.02 (2 % in beta or in the nugget's odds) that gained
        // under 1e-3 nats ends the search: the optimum is that close.
        const double step = std::hypot(y0 - x0, y1 - x1), gain = f - fy;
        x0 = y0, x1 = y1, f = fy, best = last, have_best = true;
        moved = step > 0.02 || gain > 1e-3;
        if (!moved) converged = true;
        break;
      }
      s0 *= 0.5, s1 *= 0.5;
    }
    if (converged) break;
    if (!moved) {
      if (fresh) break;
      have_h = false;  // the reused Hessian misled: recompute it here
    }
  }
  if (!have_h) {  // leave a Hessian for the next warm start
    const double fp0 = F(x0 + h, x1), fm0 = F(x0 - h, x1), f0p = F(x0, x1 + h), f0m = F(x0, x1 - h);
    const double fpp = F(x0 + h, x1 + h), fmm = F(x0 - h, x1 - h);
    h00 = (fp0 - 2 * f + fm0) / (h * h), h11 = (f0p - 2 * f + f0m) / (h * h);
    h01 = (fpp + fmm - fp0 - fm0 - f0p - f0m + 2 * f) / (2 * h * h);
  }
  int final_evals = 0;
  if (!have_best) best = evaluate(x0, x1), final_evals = 1;  // only if every scan point was NaN
  const Eval& e = best;  // evaluate(x0, x1)
  const double nu = sigmoid(x1);
  CovarianceEstimate out;
  out.beta_m = std::exp(x0);
  out.xi_db = std::sqrt(e.s2 * (1 - nu));
  out.omega_db = std::sqrt(e.s2 * nu);
  out.K_db = e.K, out.n_pl = e.n;
  out.log_posterior = -e.objective;
  out.evaluations = evals + final_evals;
  out.beta_on_bound = x0 <= lo0 + 1e-9 || x0 >= hi0 - 1e-9;
  out.h00 = h00, out.h01 = h01, out.h11 = h11;
  out.samples = y_.size();
  return out;
}

}  // namespace cas
