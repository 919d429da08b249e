#include "cas/predictor.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <cstring>
#include <stdexcept>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#include "cas/simd.hpp"

namespace cas {
namespace {

// The ml estimator's conditioning-set size m (Vecchia): 10 earlier samples.
constexpr int kVecchiaNeighbours = 10;

struct Trend {
  double K = 0, n = 0;
};

// Ordinary least squares of y on [1, g].
Trend ols(const std::vector<double>& g, const std::vector<double>& y) {
  const std::size_t N = y.size();
  double sg = 0, sy = 0;
  for (std::size_t i = 0; i < N; ++i) sg += g[i], sy += y[i];
  const double mg = sg / N, my = sy / N;
  double sgg = 0, sgy = 0;
  for (std::size_t i = 0; i < N; ++i) sgg += (g[i] - mg) * (g[i] - mg), sgy += (g[i] - mg) * (y[i] - my);
  Trend t;
  t.n = sgg > 1e-12 * std::max(1.0, mg * mg) * N ? sgy / sgg : 0.0;
  t.K = my - t.n * mg;
  return t;
}

// Weighted least squares of gamma_b ~ c0 + c1 f_b with c0, c1 >= 0.
// Returns the residual sum of squares; writes c0, c1.
double fit_nugget_sill(const std::vector<double>& f, const std::vector<double>& gam, const std::vector<double>& w,
                       double& c0, double& c1) {
  double sw = 0, sf = 0, sff = 0, sgm = 0, sfg = 0;
  for (std::size_t b = 0; b < f.size(); ++b) {
    sw += w[b], sf += w[b] * f[b], sff += w[b] * f[b] * f[b];
    sgm += w[b] * gam[b], sfg += w[b] * f[b] * gam[b];
  }
  auto sse = [&](double a0, double a1) {
    double s = 0;
    for (std::size_t b = 0; b < f.size(); ++b) {
      const double r = gam[b] - a0 - a1 * f[b];
      s += w[b] * r * r;
    }
    return s;
  };
  double best = std::numeric_limits<double>::infinity();
  const double det = sw * sff - sf * sf;
  if (det > 1e-14 * sw * sff) {
    const double a0 = (sff * sgm - sf * sfg) / det, a1 = (sw * sfg - sf * sgm) / det;
    if (a0 >= 0 && a1 >= 0) {
      c0 = a0, c1 = a1;
      return sse(a0, a1);
    }
  }
  if (sff > 0) {  // no nugget
    const double a1 = std::max(0.0, sfg / sff);
    const double s = sse(0.0, a1);
    if (s < best) best = s, c0 = 0.0, c1 = a1;
  }
  {  // pure nugget
    const double a0 = std::max(0.0, sgm / sw);
    const double s = sse(a0, 0.0);
    if (s < best) best = s, c0 = a0, c1 = 0.0;
  }
  return best;
}

}  // namespace

ChannelParams estimate_channel_params(const std::vector<Point2>& positions, const std::vector<double>& power_db,
                                      const PathLoss& path_loss, double cell_m) {
  const std::size_t N = power_db.size();
  if (N != positions.size()) throw std::invalid_argument("estimate_channel_params: positions and values differ in size");
  if (N < 3) throw std::invalid_argument("estimate_channel_params: need at least 3 samples, got " + std::to_string(N));
  std::vector<double> g(N);
  for (std::size_t i = 0; i < N; ++i) g[i] = path_loss.log_term(positions[i]);
  const Trend t = ols(g, power_db);
  std::vector<double> e(N);
  for (std::size_t i = 0; i < N; ++i) e[i] = power_db[i] - t.K - t.n * g[i];

  // Empirical semivariogram of the residuals (at most 2000 samples: 2e6 pairs).
  const std::size_t M = std::min<std::size_t>(N, 2000);
  double xmin = 1e300, xmax = -1e300, ymin = 1e300, ymax = -1e300;
  for (std::size_t i = 0; i < M; ++i) {
    xmin = std::min(xmin, positions[i][0]), xmax = std::max(xmax, positions[i][0]);
    ymin = std::min(ymin, positions[i][1]), ymax = std::max(ymax, positions[i][1]);
  }
  // The variogram is fitted out to a quarter of the sample extent's diagonal
  // (beyond, pairs are few and the exponential has long saturated), in bins
  // no wider than a cell, so the nugget and the range are resolved.
  const double max_lag = std::hypot(xmax - xmin, ymax - ymin) / 6.0;
  ChannelParams p;
  p.K_db = t.K;
  p.n_pl = t.n;
  double var = 0;
  for (double r : e) var += r * r;
  var /= std::max<std::size_t>(N - 2, 1);
  if (!(max_lag > 0)) {  // all samples in one place: no spatial information
    p.xi_db = std::sqrt(0.5 * var), p.omega_db = std::sqrt(0.5 * var), p.beta_m = 10 * cell_m;
    p.omega_db = std::max(p.omega_db, 0.05);
    return p;
  }
  const int kBins = std::clamp(static_cast<int>(std::ceil(max_lag / cell_m)), 8, 64);
  const double width = max_lag / kBins;
  std::vector<double> sum(kBins, 0), cnt(kBins, 0), dsum(kBins, 0);
  for (std::size_t i = 0; i < M; ++i)
    for (std::size_t j = i + 1; j < M; ++j) {
      const double dx = positions[i][0] - positions[j][0], dy = positions[i][1] - positions[j][1];
      const double d = std::sqrt(dx * dx + dy * dy);
      if (d <= 0 || d > max_lag) continue;
      const int b = std::min(kBins - 1, static_cast<int>(d / width));
      const double de = e[i] - e[j];
      sum[b] += 0.5 * de * de, cnt[b] += 1, dsum[b] += d;
    }
  std::vector<double> dbar, gam, w;
  // Bins with a handful of pairs are noise: with a small survey the first
  // (shortest-lag) bins hold one or two pairs, and fitting them pins the
  // nugget at whatever those pairs happen to say (often 0). The intercept is
  // better extrapolated from the bins that carry weight.
  const double min_pairs = 10.0;
  for (int b = 0; b < kBins; ++b)
    if (cnt[b] >= min_pairs) {
      // Cressie's weights N_b / gamma_b^2: a bin's semivariance has variance
      // ~ 2 gamma^2 / N_b, so the short lags (small gamma), which carry the
      // nugget and the range, are not drowned by the many pairs of the sill.
      const double g = sum[b] / cnt[b];
      dbar.push_back(dsum[b] / cnt[b]), gam.push_back(g), w.push_back(cnt[b] / std::max(g * g, 1e-12));
    }
  double best = std::numeric_limits<double>::infinity(), c0 = 0.5 * var, c1 = 0.5 * var, beta = 10 * cell_m;
  const double bmin = std::max(0.25 * cell_m, 1e-3), bmax = 2 * max_lag;
  constexpr int kBetas = 160;
  std::vector<double> f(dbar.size());
  for (int k = 0; k < kBetas && dbar.size() >= 2; ++k) {
    const double b = bmin * std::pow(bmax / bmin, static_cast<double>(k) / (kBetas - 1));
    for (std::size_t i = 0; i < dbar.size(); ++i) f[i] = 1.0 - std::exp(-dbar[i] / b);
    double a0 = 0, a1 = 0;
    const double s = fit_nugget_sill(f, gam, w, a0, a1);
    if (s < best) best = s, c0 = a0, c1 = a1, beta = b;
  }
  p.xi_db = std::sqrt(c1);
  p.beta_m = beta;
  // A floor on the nugget keeps U well conditioned when samples are adjacent.
  p.omega_db = std::max({std::sqrt(c0), 0.05, 0.02 * p.xi_db});
  return p;
}

ChannelPredictor::ChannelPredictor(const Grid& grid, PathLoss path_loss, const AssessmentConfig& cfg,
                                   std::optional<ChannelParams> true_params)
    : grid_(grid),
      path_loss_(path_loss),
      cfg_(cfg),
      estimate_(!true_params),
      reml_(kVecchiaNeighbours, grid.cell_m(), grid.nx() * grid.cell_m(), grid.ny() * grid.cell_m()),
      sampled_(grid.size(), false),
      buckets_(kBucketCells * grid.cell_m(), (grid.nx() + kBucketCells - 1) / kBucketCells,
               (grid.ny() + kBucketCells - 1) / kBucketCells) {
  if (true_params) p_ = *true_params;
  trend_prior_ = cfg.predictive == "posterior";
  if (trend_prior_ && estimate_ && cfg.estimator == "ml") {
    // Nodes 1..4 of the quadrature (predictor.hpp): fixed-parameter
    // predictors, their parameters set at each fit.
    reml_.set_prior_extent(std::hypot(grid.nx() * grid.cell_m(), grid.ny() * grid.cell_m()));
    reml_.set_variance_prior(kPriorSillDof, kPriorSillDb);
    nodes_.reserve(4);
    for (int k = 0; k < 4; ++k) nodes_.emplace_back(grid, path_loss, cfg, p_);
  }
}

bool ChannelPredictor::add_sample(Cell cell, double power_db) {
  if (!grid_.valid(cell)) throw std::out_of_range("channel sample outside the grid: cell " + std::to_string(cell));
  if (sampled_[cell]) return false;
  sampled_[cell] = true;
  add_sample_at(grid_.centre(cell), power_db);
  return true;
}

void ChannelPredictor::add_sample_at(const Point2& position, double power_db) {
  if (!(position[0] >= 0 && position[1] >= 0 && position[0] <= grid_.nx() * grid_.cell_m() &&
        position[1] <= grid_.ny() * grid_.cell_m()))
    throw std::out_of_range("channel sample outside the workspace");
  if (!std::isfinite(power_db)) throw std::invalid_argument("channel sample with a non-finite power");
  const auto id = static_cast<std::uint32_t>(pos_.size());
  pos_.push_back(position);
  site_.push_back(site_of(position));
  y_.push_back(power_db);
  g_.push_back(path_loss_.log_term(position));
  if (estimate_ && cfg_.estimator == "ml") reml_.add(position, power_db, g_.back());
  for (ChannelPredictor& n : nodes_) n.add_sample_at(position, power_db);
  buckets_.add(id, position);
  alpha_valid_ = false;
  ++generation_;
}

ChannelPredictor::Site ChannelPredictor::site_of(const Point2& p) const {
  // grid_.cell_at(p) and grid_.centre(), without the cell index's round trip
  // through an integer division.
  Site s{p};
  const double cell = grid_.cell_m(), x = std::floor(p[0] / cell), y = std::floor(p[1] / cell);
  if (!(x >= 0 && y >= 0 && x < grid_.nx() && y < grid_.ny())) return s;
  const int ix = static_cast<int>(x), iy = static_cast<int>(y);
  if ((ix + 0.5) * cell == p[0] && (iy + 0.5) * cell == p[1]) s.ix = ix, s.iy = iy;
  return s;
}

void ChannelPredictor::ensure_table() {
  if (table_xi_ == p_.xi_db && table_beta_ == p_.beta_m) return;
  const int n = kTableCells + 1;
  cov_table_.resize(static_cast<std::size_t>(n) * n);
  const double xi2 = p_.xi_db * p_.xi_db, h = grid_.cell_m();
  for (int dy = 0; dy < n; ++dy)
    for (int dx = 0; dx < n; ++dx)
      cov_table_[static_cast<std::size_t>(dy) * n + dx] = xi2 * std::exp(-h * std::sqrt(double(dx * dx + dy * dy)) / p_.beta_m);
  table_xi_ = p_.xi_db, table_beta_ = p_.beta_m;
}

double ChannelPredictor::cov_off_grid(const Site& a, const Site& b) const {
  const double dx = a.p[0] - b.p[0], dy = a.p[1] - b.p[1];
  return p_.xi_db * p_.xi_db * std::exp(-std::sqrt(dx * dx + dy * dy) / p_.beta_m);
}

void ChannelPredictor::rebuild_factor() {
  L_.resize(0, 0);
  gw_.resize(0, 2);
  yw_.resize(0);
  a00_ = a01_ = a11_ = b0_ = b1_ = 0;
  factored_ = 0;
}

void ChannelPredictor::extend_factor(std::size_t n_new) {
  // Block extension of the Cholesky factor by samples [n, n + m):
  //   L21 = U21 L11^-T,  L22 L22^T = U22 - L21 L21^T,
  // and one block of forward substitution for L^-1 Gamma and L^-1 Y.
  // With m = 1 this is the usual O(n^2) row update; the first survey comes in
  // as one block, so it costs a blocked factorisation, not n row updates.
  const Eigen::Index n = static_cast<Eigen::Index>(factored_), m = static_cast<Eigen::Index>(n_new);
  if (m == 0) return;
  if (L_.rows() < n + m) {
    // Geometric growth: the copy on resize is amortised over many rows.
    const Eigen::Index cap = std::min<Eigen::Index>(std::max<Eigen::Index>(2 * L_.rows(), n + m + 64),
                                                    std::max<Eigen::Index>(cfg_.max_trend_samples, n + m));
    L_.conservativeResize(cap, cap);
  }
  const double xi2 = p_.xi_db * p_.xi_db, omega2 = p_.omega_db * p_.omega_db;
  ensure_table();
  auto block_cov = [&](Eigen::Index r0, Eigen::Index rows, Eigen::Index c0, Eigen::Index cols) {
    Eigen::MatrixXd C(rows, cols);
    for (Eigen::Index j = 0; j < cols; ++j)
      for (Eigen::Index i = 0; i < rows; ++i)
        C(i, j) = cov(site_[static_cast<std::size_t>(r0 + i)], site_[static_cast<std::size_t>(c0 + j)]);
    return C;
  };
  Eigen::MatrixXd U22 = block_cov(n, m, n, m);
  U22.diagonal().array() += omega2;
  Eigen::MatrixXd G2(m, 2);
  Eigen::VectorXd y2(m);
  for (Eigen::Index i = 0; i < m; ++i) {
    G2(i, 0) = 1.0, G2(i, 1) = g_[static_cast<std::size_t>(n + i)];
    y2(i) = y_[static_cast<std::size_t>(n + i)];
  }
  if (n > 0 && m == 1) {
    // The per-step case: a triangular solve with one vector (no blocked TRSM
    // or GEMM packing, which dominate at this size).
    Eigen::VectorXd l = block_cov(0, n, n, 1).col(0);
    L_.topLeftCorner(n, n).triangularView<Eigen::Lower>().solveInPlace(l);
    L_.block(n, 0, 1, n) = l.transpose();
    U22(0, 0) -= l.squaredNorm();
    G2.row(0).noalias() -= l.transpose() * gw_;
    y2(0) -= l.dot(yw_);
  } else if (n > 0) {
    Eigen::MatrixXd L21t = block_cov(0, n, n, m);  // U12, n x m
    L_.topLeftCorner(n, n).triangularView<Eigen::Lower>().solveInPlace(L21t);
    L_.block(n, 0, m, n) = L21t.transpose();
    {
      U22.noalias() -= L21t.transpose() * L21t;
      G2.noalias() -= L21t.transpose() * gw_;
      y2.noalias() -= L21t.transpose() * yw_;
    }
  }
  Eigen::LLT<Eigen::MatrixXd> llt(U22);
  if (llt.info() != Eigen::Success) {
    // Numerically semi-definite (coincident samples with a tiny nugget): a
    // jitter of 1e-9 of the sill keeps the factor usable.
    U22.diagonal().array() += 1e-9 * (xi2 + omega2);
    llt.compute(U22);
    if (llt.info() != Eigen::Success) throw std::runtime_error("ChannelPredictor: covariance not positive definite");
  }
  L_.block(n, n, m, m) = llt.matrixL();
  L_.block(n, n, m, m).triangularView<Eigen::StrictlyUpper>().setZero();
  llt.matrixL().solveInPlace(G2);
  llt.matrixL().solveInPlace(y2);
  gw_.conservativeResize(n + m, 2);
  yw_.conservativeResize(n + m);
  gw_.bottomRows(m) = G2;
  yw_.tail(m) = y2;
  a00_ += G2.col(0).squaredNorm(), a01_ += G2.col(0).dot(G2.col(1)), a11_ += G2.col(1).squaredNorm();
  b0_ += G2.col(0).dot(y2), b1_ += G2.col(1).dot(y2);
  factored_ = static_cast<std::size_t>(n + m);
}

void ChannelPredictor::refresh() {
  const std::size_t N = pos_.size();
  if (N == 0) throw std::logic_error("ChannelPredictor: no channel samples to predict from");
  // Refit when the set has grown by a quarter since the last fit: often
  // enough that a robot's own path samples (the short lags a sparse survey
  // lacks) soon shape the estimate, rarely enough that rebuilding the factor
  // stays cheap (geometric schedule, amortised O(N^2) per sample).
  if (estimate_ && (!fitted_ || (4 * N >= 5 * fitted_at_ && N > fitted_at_))) {
    node_weight_.clear();
    if (cfg_.estimator == "ml" && N >= kMinMlSamples) {
      last_fit_ = reml_.fit(last_fit_);
      p_.xi_db = last_fit_->xi_db, p_.beta_m = last_fit_->beta_m, p_.omega_db = last_fit_->omega_db;
      // s2 integrated out under its flat prior on log s2 (plugin): the
      // predictive is Student-t with N - 2 degrees of freedom and scale delta
      // (at s2 = RSS / (N - 2)), whose variance is delta^2 (N - 2) / (N - 4).
      // Under s2's conjugate prior (posterior) the same with N - 2 + nu0
      // degrees of freedom, at s2 = (nu0 s0^2 + RSS) / (N - 2 + nu0).
      const double dof = static_cast<double>(N) - 2.0 + reml_.variance_prior_dof();
      var_scale_ = dof / (dof - 2.0);
      if (!nodes_.empty()) update_nodes();
    } else if (cfg_.estimator != "ml" && N >= 3) {
      const ChannelParams q = estimate_channel_params(pos_, y_, path_loss_, grid_.cell_m());
      p_.xi_db = q.xi_db, p_.beta_m = q.beta_m, p_.omega_db = q.omega_db;
    } else {
      // Too few samples for a variogram: a vague covariance until there are.
      p_.xi_db = 4.0, p_.beta_m = 10 * grid_.cell_m(), p_.omega_db = 2.0;
    }
    fitted_ = true;
    fitted_at_ = N;
    rebuild_factor();
  }
  fitted_ = true;
  const std::size_t target = std::min<std::size_t>(N, static_cast<std::size_t>(cfg_.max_trend_samples));
  const bool grew = factored_ < target;
  if (grew) extend_factor(target - factored_);
  if (grew || !alpha_valid_) {
    // The prior on n_PL (predictive = posterior) is one more term of the
    // normal equations: precision 1 / sd^2, and mean / sd^2 on the right.
    double a11 = a11_, b1 = b1_;
    if (trend_prior_) {
      const double prec = 1.0 / (kPriorNplSd * kPriorNplSd);
      a11 += prec, b1 += prec * kPriorNplMean;
    }
    const double det = a00_ * a11 - a01_ * a01_;
    if (det > 1e-12 * std::max(1.0, a00_ * a11)) {
      d00_ = a11 / det, d01_ = -a01_ / det, d11_ = a00_ / det;
      theta0_ = d00_ * b0_ + d01_ * b1;
      theta1_ = d01_ * b0_ + d11_ * b1;
    } else {
      // Samples at a single distance: n_PL is not identifiable; fit K alone.
      d00_ = 1.0 / std::max(a00_, 1e-300), d01_ = 0, d11_ = 0;
      theta0_ = b0_ / std::max(a00_, 1e-300), theta1_ = 0;
    }
    alpha_valid_ = false;
  }
  p_.K_db = theta0_;
  p_.n_pl = theta1_;
}

void ChannelPredictor::set_covariance(const ChannelParams& p, double var_scale) {
  p_.xi_db = p.xi_db, p_.beta_m = p.beta_m, p_.omega_db = p.omega_db;
  var_scale_ = var_scale;
  rebuild_factor();
  alpha_valid_ = false;
  ++generation_;
}

void ChannelPredictor::update_nodes() {
  // The Laplace approximation N(x^, H^-1) of the posterior of x = (log beta,
  // logit nu), integrated by the 5-node rule of predictor.hpp.
  const CovarianceEstimate& e = *last_fit_;
  const Eigen::Vector2d mode(std::log(e.beta_m), std::log(e.omega_db * e.omega_db) - std::log(e.xi_db * e.xi_db));
  Eigen::Matrix2d H;
  H << e.h00, e.h01, e.h01, e.h11;
  if (!(e.h00 > 0 && e.h11 > 0 && e.h00 * e.h11 - e.h01 * e.h01 > 1e-12 * e.h00 * e.h11)) {
    // Not convex at the estimate (beta on a bound, a flat ridge): unit
    // curvature (one standard deviation = a factor e), correlation ignored.
    H << std::max(std::abs(e.h00), 1.0), 0.0, 0.0, std::max(std::abs(e.h11), 1.0);
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(H);  // H^-1 has the same axes
  const double f_mode = -e.log_posterior;
  constexpr double kMaxSd = 1.5;  // a node at most sqrt(3) 1.5 = 2.6 (a factor 13) from the mode
  node_weight_.assign(1, 1.0 / 3.0);
  const double lo = reml_.log_beta_min(), hi = reml_.log_beta_max();
  int k = 0;
  for (int axis = 0; axis < 2; ++axis) {
    const double sd = std::min(1.0 / std::sqrt(std::max(eig.eigenvalues()(axis), 1e-300)), kMaxSd);
    for (const double sign : {-1.0, 1.0}) {
      Eigen::Vector2d x = mode + sign * std::sqrt(3.0) * sd * eig.eigenvectors().col(axis);
      x(0) = std::clamp(x(0), lo, hi);
      x(1) = std::clamp(x(1), -9.21, 9.21);
      const VecchiaReml::Eval ev = reml_.evaluate(x(0), x(1));
      const Eigen::Vector2d d = x - mode;
      // log(posterior / Gaussian) at the node, relative to the mode.
      const double log_ratio = std::clamp(-(ev.objective - f_mode) + 0.5 * d.dot(H * d), -3.0, 3.0);
      node_weight_.push_back(std::exp(log_ratio) / 6.0);
      const double nu = 1.0 / (1.0 + std::exp(-x(1)));
      ChannelParams p;
      p.xi_db = std::sqrt(ev.s2 * (1 - nu)), p.beta_m = std::exp(x(0)), p.omega_db = std::sqrt(ev.s2 * nu);
      nodes_[static_cast<std::size_t>(k++)].set_covariance(p, var_scale_);
    }
  }
  double total = 0;
  for (const double w : node_weight_) total += w;
  for (double& w : node_weight_) w /= total;
}

std::vector<ChannelPredictor::Node> ChannelPredictor::posterior_nodes() {
  refresh();
  std::vector<Node> out;
  for (std::size_t j = 0; j < node_weight_.size(); ++j)
    out.push_back({j == 0 ? p_ : nodes_[j - 1].params(), node_weight_[j]});
  return out;
}

ChannelParams ChannelPredictor::params() {
  refresh();
  return p_;
}

std::array<double, 4> ChannelPredictor::trend_covariance() {
  refresh();
  return {d00_, d01_, d01_, d11_};
}

void ChannelPredictor::predict_global(const std::vector<Point2>& queries, std::vector<Prediction>& out) {
  const Eigen::Index N = static_cast<Eigen::Index>(factored_);
  const auto L = L_.topLeftCorner(N, N).triangularView<Eigen::Lower>();
  if (!alpha_valid_) {
    // alpha = U^-1 (Y - Gamma theta^) = L^-T (yw - Gw theta^)
    Eigen::VectorXd a = yw_ - gw_.col(0) * theta0_ - gw_.col(1) * theta1_;
    L.transpose().solveInPlace(a);
    alpha_.assign(a.data(), a.data() + N);
    alpha_valid_ = true;
  }
  const Eigen::Map<const Eigen::VectorXd> alpha(alpha_.data(), N);
  const Eigen::Index Q = static_cast<Eigen::Index>(queries.size());
  const double xi2 = p_.xi_db * p_.xi_db;
  ensure_table();
  Eigen::MatrixXd V(N, Q);  // Phi
  for (Eigen::Index c = 0; c < Q; ++c) {
    const Site q = site_of(queries[static_cast<std::size_t>(c)]);
    for (Eigen::Index i = 0; i < N; ++i) V(i, c) = cov(site_[static_cast<std::size_t>(i)], q);
  }
  const Eigen::VectorXd means = V.transpose() * alpha;
  L.solveInPlace(V);  // L^-1 Phi
  const Eigen::MatrixXd GtV = gw_.topRows(N).transpose() * V;
  const double sill = xi2 + p_.omega_db * p_.omega_db;
  out.resize(queries.size());
  for (Eigen::Index c = 0; c < Q; ++c) {
    const double g = path_loss_.log_term(queries[c]);
    const double r0 = 1.0 - GtV(0, c), r1 = g - GtV(1, c);
    const double var = sill - V.col(c).squaredNorm() + r0 * (d00_ * r0 + d01_ * r1) + r1 * (d01_ * r0 + d11_ * r1);
    out[c] = {theta0_ + theta1_ * g + means(c), std::sqrt(std::max(var_scale_ * var, 1e-12))};
  }
}

// predict_local's neighbourhood of `anchor`, the lower Cholesky factor L of
// its covariance and the rows [L^-1 1, L^-1 g, L^-1 res] (ensure_table first).
void ChannelPredictor::factor_local(const Point2& anchor) {
  buckets_.nearest(anchor, static_cast<std::size_t>(cfg_.neighbourhood), pos_, local_ids_);
  const std::size_t K = local_ids_.size();
  const double xi2 = p_.xi_db * p_.xi_db, omega2 = p_.omega_db * p_.omega_db;
  local_L_.assign(K * K, 0.0);
  local_inv_diag_.resize(K);
  local_w_.resize(3 * K);  // rows of [L^-1 1, L^-1 g, L^-1 res], interleaved
  double* L = local_L_.data();
  for (std::size_t r = 0; r < K; ++r) {
    const Site& sr = site_[local_ids_[r]];
    double* Lr = L + r * K;
    for (std::size_t c = 0; c < r; ++c) {
      const double* Lc = L + c * K;
      double v = cov(sr, site_[local_ids_[c]]);
      for (std::size_t t = 0; t < c; ++t) v -= Lr[t] * Lc[t];
      Lr[c] = v * local_inv_diag_[c];
    }
    double v = xi2 + omega2;
    for (std::size_t t = 0; t < r; ++t) v -= Lr[t] * Lr[t];
    if (!(v > 0)) throw std::runtime_error("ChannelPredictor: local covariance not positive definite");
    local_inv_diag_[r] = 1.0 / std::sqrt(v);
    const std::uint32_t id = local_ids_[r];
    double w0 = 1.0, w1 = g_[id], w2 = y_[id] - theta0_ - theta1_ * g_[id];
    for (std::size_t t = 0; t < r; ++t) {
      const double l = Lr[t];
      w0 -= l * local_w_[3 * t], w1 -= l * local_w_[3 * t + 1], w2 -= l * local_w_[3 * t + 2];
    }
    local_w_[3 * r] = w0 * local_inv_diag_[r];
    local_w_[3 * r + 1] = w1 * local_inv_diag_[r];
    local_w_[3 * r + 2] = w2 * local_inv_diag_[r];
  }
}

void ChannelPredictor::predict_local(const Point2& anchor, const std::vector<Point2>& queries,
                                     std::vector<Prediction>& out) {
  // Kriging on the K nearest samples with one lower Cholesky factor L of U_K
  // and one forward substitution per query: with v = L^-1 phi, w = L^-1 (Y -
  // Gamma theta^) and Gw = L^-1 Gamma, the mean term phi^T U^-1 (Y - Gamma
  // theta^) is v^T w, phi^T U^-1 phi is |v|^2 and Gamma^T U^-1 phi is Gw^T v.
  // Plain loops on the predictor's own buffers: at K = 24 and 49 queries the
  // blocked solves of a general library spend most of their time in set-up.
  //
  // The neighbourhood, L and the w rows depend on the samples (generation_),
  // the anchor and the parameters only: a planner asks with the same ones
  // once per depth of its search, and they are kept until one changes.
  ensure_table();
  const std::array<double, 7> key{anchor[0], anchor[1], p_.xi_db, p_.omega_db, p_.beta_m, theta0_, theta1_};
  if (local_generation_ != generation_ || std::memcmp(key.data(), local_key_.data(), sizeof key) != 0) {
    local_generation_ = ~std::uint64_t{0};  // no factor while it is being made (factor_local can throw)
    factor_local(anchor);
    local_generation_ = generation_, local_key_ = key;
  }
  const std::size_t K = local_ids_.size();
  const double* L = local_L_.data();
  const double sill = p_.xi_db * p_.xi_db + p_.omega_db * p_.omega_db;
  // Queries in blocks of kLanes, interleaved (v[r * kLanes + j]): each row
  // of L is read once per block, and the lanes are independent sums (each
  // still in the order t = 0, 1, ...), two at a time with SSE2 where there is
  // one (the same IEEE products and differences as the scalar loop).
  constexpr std::size_t kLanes = 8;
  static_assert(kLanes == 8, "four SSE2 pairs");
  local_v_.resize(K * kLanes);
  out.resize(queries.size());
#if defined(__SSE2__)
  const bool sse2 = vector_paths();
#else
  const bool sse2 = false;
#endif
#if defined(CAS_AVX2_PATH)
  const bool avx2 = avx2_paths();
#endif
  for (std::size_t c0 = 0; c0 < queries.size(); c0 += kLanes) {
    const std::size_t lanes = std::min(kLanes, queries.size() - c0);
    // A last block of one or two queries (49 candidates: one) computes one
    // pair of lanes, not four: the same operations in each lane it keeps.
    const std::size_t active = lanes <= 2 ? 2 : kLanes;
    Site q[kLanes];
    for (std::size_t j = 0; j < active; ++j) q[j] = site_of(queries[c0 + std::min(j, lanes - 1)]);
    double acc[4 * kLanes] = {};
    double *vv = acc, *gv0 = acc + kLanes, *gv1 = acc + 2 * kLanes, *mean = acc + 3 * kLanes;
    double* V = local_v_.data();
#if defined(CAS_AVX2_PATH)
    if (avx2 && active == kLanes)
      query_block_avx2(q, V, acc);
    else
#endif
    for (std::size_t r = 0; r < K; ++r) {
      const double* Lr = L + r * K;
      const Site& sr = site_[local_ids_[r]];
      double v[kLanes];
      for (std::size_t j = 0; j < active; ++j) v[j] = cov(sr, q[j]);
      if (!sse2) {
        for (std::size_t t = 0; t < r; ++t) {
          const double l = Lr[t];
          for (std::size_t j = 0; j < active; ++j) v[j] -= l * V[t * kLanes + j];
        }
      }
#if defined(__SSE2__)
      else if (active == 2) {
        __m128d v01 = _mm_loadu_pd(v);
        for (std::size_t t = 0; t < r; ++t)
          v01 = _mm_sub_pd(v01, _mm_mul_pd(_mm_set1_pd(Lr[t]), _mm_loadu_pd(V + t * kLanes)));
        _mm_storeu_pd(v, v01);
      } else {
        __m128d v01 = _mm_loadu_pd(v), v23 = _mm_loadu_pd(v + 2), v45 = _mm_loadu_pd(v + 4), v67 = _mm_loadu_pd(v + 6);
        for (std::size_t t = 0; t < r; ++t) {
          const __m128d l = _mm_set1_pd(Lr[t]);
          const double* Vt = V + t * kLanes;
          v01 = _mm_sub_pd(v01, _mm_mul_pd(l, _mm_loadu_pd(Vt)));
          v23 = _mm_sub_pd(v23, _mm_mul_pd(l, _mm_loadu_pd(Vt + 2)));
          v45 = _mm_sub_pd(v45, _mm_mul_pd(l, _mm_loadu_pd(Vt + 4)));
          v67 = _mm_sub_pd(v67, _mm_mul_pd(l, _mm_loadu_pd(Vt + 6)));
        }
        _mm_storeu_pd(v, v01), _mm_storeu_pd(v + 2, v23), _mm_storeu_pd(v + 4, v45), _mm_storeu_pd(v + 6, v67);
      }
#endif
      const double inv = local_inv_diag_[r], w0 = local_w_[3 * r], w1 = local_w_[3 * r + 1], w2 = local_w_[3 * r + 2];
      for (std::size_t j = 0; j < active; ++j) {
        const double x = v[j] * inv;
        V[r * kLanes + j] = x;
        vv[j] += x * x, gv0[j] += w0 * x, gv1[j] += w1 * x, mean[j] += w2 * x;
      }
    }
    for (std::size_t j = 0; j < lanes; ++j) {
      const std::size_t c = c0 + j;
      const double g = path_loss_.log_term(queries[c]);
      const double r0 = 1.0 - gv0[j], r1 = g - gv1[j];
      const double var = sill - vv[j] + r0 * (d00_ * r0 + d01_ * r1) + r1 * (d01_ * r0 + d11_ * r1);
      out[c] = {theta0_ + theta1_ * g + mean[j], std::sqrt(std::max(var_scale_ * var, 1e-12))};
    }
  }
}

#if defined(CAS_AVX2_PATH)
__attribute__((target("avx2"))) void ChannelPredictor::query_block_avx2(const Site* q, double* V, double* acc) const {
  // Lanes 0-3 in a, 4-7 in b. A row whose eight covariances are all table
  // entries (both cells on the grid, at most kTableCells apart) looks them up
  // with the offsets computed in AVX2 integer lanes; any other row calls cov().
  const std::size_t K = local_ids_.size();
  const double* L = local_L_.data();
  alignas(32) int qx[8], qy[8];
  bool lanes_on_grid = true;
  for (int j = 0; j < 8; ++j) qx[j] = q[j].ix, qy[j] = q[j].iy, lanes_on_grid = lanes_on_grid && q[j].ix != kOffGrid;
  const __m256i qxv = _mm256_load_si256(reinterpret_cast<const __m256i*>(qx));
  const __m256i qyv = _mm256_load_si256(reinterpret_cast<const __m256i*>(qy));
  const __m256i lim = _mm256_set1_epi32(kTableCells), row = _mm256_set1_epi32(kTableCells + 1);
  const __m256d zero = _mm256_setzero_pd();
  __m256d vva = zero, vvb = zero, g0a = zero, g0b = zero, g1a = zero, g1b = zero, ma = zero, mb = zero;
  for (std::size_t r = 0; r < K; ++r) {
    const Site& sr = site_[local_ids_[r]];
    alignas(32) double v[8];
    bool looked_up = false;
    if (lanes_on_grid && sr.ix != kOffGrid) {
      const __m256i dx = _mm256_abs_epi32(_mm256_sub_epi32(_mm256_set1_epi32(sr.ix), qxv));
      const __m256i dy = _mm256_abs_epi32(_mm256_sub_epi32(_mm256_set1_epi32(sr.iy), qyv));
      const __m256i far = _mm256_or_si256(_mm256_cmpgt_epi32(dx, lim), _mm256_cmpgt_epi32(dy, lim));
      if (_mm256_testz_si256(far, far)) {
        alignas(32) int at[8];
        _mm256_store_si256(reinterpret_cast<__m256i*>(at), _mm256_add_epi32(_mm256_mullo_epi32(dy, row), dx));
        for (int j = 0; j < 8; ++j) v[j] = cov_table_[static_cast<std::size_t>(at[j])];
        looked_up = true;
      }
    }
    if (!looked_up)
      for (int j = 0; j < 8; ++j) v[j] = cov(sr, q[j]);
    __m256d a = _mm256_load_pd(v), b = _mm256_load_pd(v + 4);
    const double* Lr = L + r * K;
    for (std::size_t t = 0; t < r; ++t) {
      const __m256d l = _mm256_set1_pd(Lr[t]);
      a = _mm256_sub_pd(a, _mm256_mul_pd(l, _mm256_loadu_pd(V + t * 8)));
      b = _mm256_sub_pd(b, _mm256_mul_pd(l, _mm256_loadu_pd(V + t * 8 + 4)));
    }
    const __m256d inv = _mm256_set1_pd(local_inv_diag_[r]);
    const __m256d xa = _mm256_mul_pd(a, inv), xb = _mm256_mul_pd(b, inv);
    _mm256_storeu_pd(V + r * 8, xa), _mm256_storeu_pd(V + r * 8 + 4, xb);
    const __m256d w0 = _mm256_set1_pd(local_w_[3 * r]), w1 = _mm256_set1_pd(local_w_[3 * r + 1]);
    const __m256d w2 = _mm256_set1_pd(local_w_[3 * r + 2]);
    vva = _mm256_add_pd(vva, _mm256_mul_pd(xa, xa)), vvb = _mm256_add_pd(vvb, _mm256_mul_pd(xb, xb));
    g0a = _mm256_add_pd(g0a, _mm256_mul_pd(w0, xa)), g0b = _mm256_add_pd(g0b, _mm256_mul_pd(w0, xb));
    g1a = _mm256_add_pd(g1a, _mm256_mul_pd(w1, xa)), g1b = _mm256_add_pd(g1b, _mm256_mul_pd(w1, xb));
    ma = _mm256_add_pd(ma, _mm256_mul_pd(w2, xa)), mb = _mm256_add_pd(mb, _mm256_mul_pd(w2, xb));
  }
  _mm256_storeu_pd(acc, vva), _mm256_storeu_pd(acc + 4, vvb);
  _mm256_storeu_pd(acc + 8, g0a), _mm256_storeu_pd(acc + 12, g0b);
  _mm256_storeu_pd(acc + 16, g1a), _mm256_storeu_pd(acc + 20, g1b);
  _mm256_storeu_pd(acc + 24, ma), _mm256_storeu_pd(acc + 28, mb);
}
#endif

void ChannelPredictor::predict(const Point2& anchor, const std::vector<Point2>& queries,
                               std::vector<Prediction>& out) {
  refresh();
  const std::size_t N = pos_.size();
  if (N <= static_cast<std::size_t>(cfg_.neighbourhood) && N == factored_)
    predict_global(queries, out);
  else
    predict_local(anchor, queries, out);
  if (node_weight_.empty()) return;
  // The quadrature's mixture (predictor.hpp), about node 0's mean m0 (no
  // cancellation): mean m0 + sum w_j d_j, variance sum w_j (s_j^2 + d_j^2) -
  // (sum w_j d_j)^2, d_j = m_j - m0.
  std::vector<double> shift(out.size(), 0.0), second(out.size());
  for (std::size_t c = 0; c < out.size(); ++c) second[c] = node_weight_[0] * out[c].std_db * out[c].std_db;
  for (std::size_t j = 1; j < node_weight_.size(); ++j) {
    nodes_[j - 1].predict(anchor, queries, node_out_);
    const double w = node_weight_[j];
    for (std::size_t c = 0; c < out.size(); ++c) {
      const double d = node_out_[c].mean_db - out[c].mean_db, s = node_out_[c].std_db;
      shift[c] += w * d, second[c] += w * (s * s + d * d);
    }
  }
  for (std::size_t c = 0; c < out.size(); ++c) {
    out[c].mean_db += shift[c];
    out[c].std_db = std::sqrt(std::max(second[c] - shift[c] * shift[c], 1e-12));
  }
}

Prediction ChannelPredictor::predict(const Point2& q) {
  std::vector<Prediction> out;
  predict(q, {q}, out);
  return out[0];
}

}  // namespace cas
