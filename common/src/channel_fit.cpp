#include "cas/channel_fit.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>
#include <stdexcept>
#include <unordered_map>
#include <utility>

#include "cas/channel.hpp"
#include "cas/detection.hpp"
#include "cas/estimator.hpp"
#include "cas/grid.hpp"
#include "cas/rng.hpp"

namespace cas {
namespace {
PathLoss path_loss(const Scenario& s) { return {s.base_station.position_m, s.channel.min_distance_m}; }

void check_sizes(const std::vector<Point2>& positions, const std::vector<double>& power_db) {
  if (positions.size() != power_db.size())
    throw std::invalid_argument("channel samples: " + std::to_string(positions.size()) + " positions but " +
                                std::to_string(power_db.size()) + " powers");
}
}  // namespace

ChannelSites group_by_cell(const Scenario& s, const std::vector<Point2>& positions, const std::vector<double>& power_db) {
  check_sizes(positions, power_db);
  const Grid grid(s.workspace);
  ChannelSites out;
  out.readings = positions.size();
  std::unordered_map<Cell, std::size_t> site_of;
  std::vector<Point2> pos_sum;
  std::vector<double> sum;
  std::vector<bool> one_position;
  std::vector<std::size_t> site(positions.size());
  for (std::size_t i = 0; i < positions.size(); ++i) {
    // Points on the workspace's far edges belong to the last cell.
    const Point2& p = positions[i];
    const int ix = std::clamp(static_cast<int>(std::floor(p[0] / s.workspace.cell_m)), 0, grid.nx() - 1);
    const int iy = std::clamp(static_cast<int>(std::floor(p[1] / s.workspace.cell_m)), 0, grid.ny() - 1);
    const auto [it, fresh] = site_of.try_emplace(grid.index(ix, iy), out.pos.size());
    const std::size_t k = it->second;
    if (fresh) {
      out.pos.push_back(p), out.count.push_back(0), pos_sum.push_back({0.0, 0.0}), sum.push_back(0.0);
      one_position.push_back(true);
    }
    ++out.count[k];
    pos_sum[k][0] += p[0], pos_sum[k][1] += p[1], sum[k] += power_db[i];
    one_position[k] = one_position[k] && p == out.pos[k];
    site[i] = k;
  }
  out.mean_db.resize(out.pos.size());
  for (std::size_t k = 0; k < out.pos.size(); ++k) {
    const double n = static_cast<double>(out.count[k]);
    out.mean_db[k] = out.count[k] == 1 ? sum[k] : sum[k] / n;
    if (!one_position[k]) out.pos[k] = {pos_sum[k][0] / n, pos_sum[k][1] / n};
  }
  for (std::size_t i = 0; i < positions.size(); ++i) {
    const double d = power_db[i] - out.mean_db[site[i]];
    out.within_ss += d * d;
  }
  return out;
}

namespace {
// fit_channel's order of the sites: a seeded partial Fisher-Yates, the first
// n = min(N, kMaxFitSamples) of it (a good Vecchia ordering).
std::vector<std::size_t> fit_order(const Scenario& s, std::size_t N) {
  const std::size_t n = std::min(N, kMaxFitSamples);
  std::vector<std::size_t> order(N);
  for (std::size_t i = 0; i < N; ++i) order[i] = i;
  Rng rng(s.seed, Purpose::survey, 1);
  for (std::size_t i = 0; i < n; ++i) std::swap(order[i], order[i + rng.below(N - i)]);
  return order;
}

void require_sites(const Scenario& s, std::size_t sites) {
  if (s.assessment.estimator == "ml" && sites < kMinMlSamples)
    throw std::invalid_argument("the ml estimator needs at least " + std::to_string(kMinMlSamples) +
                                " samples at distinct cells, got " + std::to_string(sites));
}

// The 95 % interval of exp(m +- 1.96 sd).
Interval log_normal_ci(double m, double sd) { return {std::exp(m - 1.959964 * sd), std::exp(m + 1.959964 * sd)}; }
}  // namespace

ChannelFit fit_channel(const Scenario& s, const std::vector<Point2>& positions, const std::vector<double>& power_db) {
  ChannelFit f = fit_channel(s, group_by_cell(s, positions, power_db));
  f.samples = positions.size();
  return f;
}

ChannelFit fit_channel(const Scenario& s, const ChannelSites& sites) {
  const std::size_t N = sites.pos.size();
  if (sites.mean_db.size() != N || sites.count.size() != N)
    throw std::invalid_argument("channel sites: positions, means and counts differ in size");
  require_sites(s, N);
  ChannelFit f;
  f.samples = 0;
  for (const std::size_t c : sites.count) f.samples += c;
  f.sites = N;
  if (sites.readings == f.samples && f.samples > N) f.repeat_noise_db = std::sqrt(sites.within_ss / static_cast<double>(f.samples - N));
  f.estimator = s.assessment.estimator;
  if (s.assessment.estimator == "ml") {
    const std::vector<std::size_t> order = fit_order(s, N);
    const std::size_t n = std::min(N, kMaxFitSamples);
    const auto pl = path_loss(s);
    VecchiaReml v(10, s.workspace.cell_m, s.workspace.width_m, s.workspace.height_m);
    if (s.assessment.predictive == "posterior") {  // the predictor's priors (predictor.hpp)
      v.set_prior_extent(std::hypot(s.workspace.width_m, s.workspace.height_m));
      v.set_variance_prior(kPriorSillDof, kPriorSillDb);
    }
    for (std::size_t i = 0; i < n; ++i) v.add(sites.pos[order[i]], sites.mean_db[order[i]], pl.log_term(sites.pos[order[i]]));
    const CovarianceEstimate e = v.fit();
    f.params = {e.K_db, e.n_pl, e.xi_db, e.beta_m, e.omega_db};
    f.fit_samples = n;
    // The posterior's spread (channel_fit.hpp). Cov(theta) = s2 A^-1 (A the
    // whitened normal equations, in correlation units), times the Student-t
    // factor; with predictive = posterior the prior on n_PL joins A.
    const double x0 = std::log(e.beta_m), x1 = std::log(e.omega_db * e.omega_db) - std::log(e.xi_db * e.xi_db);
    const VecchiaReml::Eval ev = v.evaluate(x0, x1);
    const double dof = ev.dof, t_factor = dof / (dof - 2.0);  // n >= kMinMlSamples: dof >= 3
    double a11 = ev.a11 / ev.s2;
    if (s.assessment.predictive == "posterior") {
      const double prec = 1.0 / (kPriorNplSd * kPriorNplSd);
      // theta with the prior: the GLS normal equations plus the prior's term.
      const double A00 = ev.a00 / ev.s2, A01 = ev.a01 / ev.s2, A11 = a11 + prec;
      const double c0 = A00 * e.K_db + A01 * e.n_pl, c1 = A01 * e.K_db + a11 * e.n_pl + prec * kPriorNplMean;
      const double det = A00 * A11 - A01 * A01;
      f.params.K_db = (A11 * c0 - A01 * c1) / det, f.params.n_pl = (A00 * c1 - A01 * c0) / det;
      a11 = A11;
    }
    const double A00 = ev.a00 / ev.s2, A01 = ev.a01 / ev.s2, det = A00 * a11 - A01 * A01;
    if (det > 0) {
      f.K_sd = std::sqrt(a11 / det * t_factor), f.n_pl_sd = std::sqrt(A00 / det * t_factor);
    } else {  // one distance only: n_PL not identified
      f.K_sd = std::sqrt(t_factor / A00), f.n_pl_sd = std::numeric_limits<double>::infinity();
    }
    double s00 = 1, s11 = 1;  // the Laplace covariance of (log beta, logit nu); unit where not convex
    const double hdet = e.h00 * e.h11 - e.h01 * e.h01;
    if (e.h00 > 0 && e.h11 > 0 && hdet > 1e-12 * e.h00 * e.h11) s00 = e.h11 / hdet, s11 = e.h00 / hdet;
    const double nu = 1.0 / (1.0 + std::exp(-x1)), var_log_s2 = 2.0 / dof;
    f.beta_ci = log_normal_ci(x0, std::sqrt(s00));
    // log xi = (log s2 + log(1 - nu)) / 2, d log(1 - nu) / d logit nu = -nu;
    // log omega = (log s2 + log nu) / 2, d log nu / d logit nu = 1 - nu.
    f.xi_ci = log_normal_ci(std::log(e.xi_db), 0.5 * std::sqrt(var_log_s2 + nu * nu * s11));
    f.omega_ci = log_normal_ci(std::log(e.omega_db), 0.5 * std::sqrt(var_log_s2 + (1 - nu) * (1 - nu) * s11));
  } else {
    AssessmentConfig a = s.assessment;  // the trend from the first max_trend_samples (bounded)
    ChannelPredictor pred(Grid(s.workspace), path_loss(s), a, std::nullopt);
    for (std::size_t i = 0; i < N; ++i) pred.add_sample_at(sites.pos[i], sites.mean_db[i]);
    f.params = pred.params();
  }
  return f;
}

ChannelPredictionReport predict_channel_report(const Scenario& s, const std::vector<Point2>& positions,
                                               const std::vector<double>& power_db,
                                               const std::vector<Point2>& queries, bool true_params) {
  const ChannelSites sites = group_by_cell(s, positions, power_db);
  const std::size_t N = sites.pos.size();
  if (!true_params) require_sites(s, N);
  AssessmentConfig a = s.assessment;
  a.max_trend_samples = std::max<int>(a.max_trend_samples, static_cast<int>(N));
  std::optional<ChannelParams> tp;
  if (true_params) tp = ChannelParams::from(s.channel);
  ChannelPredictor pred(Grid(s.workspace), path_loss(s), a, tp);
  for (const std::size_t i : fit_order(s, N)) pred.add_sample_at(sites.pos[i], sites.mean_db[i]);
  const LinkModel link(s.channel);
  ChannelPredictionReport r;
  r.points.resize(queries.size());
  std::vector<Prediction> p;
  for (std::size_t i = 0; i < queries.size(); ++i) {
    pred.predict(queries[i], {queries[i]}, p);
    r.points[i] = {p[0].mean_db, p[0].std_db, q_function((link.power_threshold_db() - p[0].mean_db) / p[0].std_db)};  // eq. 13
  }
  r.params = pred.params();
  r.power_threshold_db = link.power_threshold_db();
  r.samples = positions.size(), r.sites = N;
  r.predictive = s.assessment.predictive;
  return r;
}

std::vector<PointPrediction> predict_channel(const Scenario& s, const std::vector<Point2>& positions,
                                             const std::vector<double>& power_db, const std::vector<Point2>& queries,
                                             bool true_params) {
  return predict_channel_report(s, positions, power_db, queries, true_params).points;
}

}  // namespace cas
