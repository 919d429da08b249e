#include "cas/channel_fit.hpp"

#include <algorithm>
#include <optional>
#include <stdexcept>
#include <utility>

#include "cas/channel.hpp"
#include "cas/detection.hpp"
#include "cas/estimator.hpp"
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

ChannelFit fit_channel(const Scenario& s, const std::vector<Point2>& positions, const std::vector<double>& power_db) {
  check_sizes(positions, power_db);
  ChannelFit f;
  f.samples = positions.size();
  f.estimator = s.assessment.estimator;
  if (s.assessment.estimator == "ml") {
    const std::size_t N = positions.size(), n = std::min(N, kMaxFitSamples);
    std::vector<std::size_t> order(N);
    for (std::size_t i = 0; i < N; ++i) order[i] = i;
    Rng rng(s.seed, Purpose::survey, 1);
    for (std::size_t i = 0; i < n; ++i) std::swap(order[i], order[i + rng.below(N - i)]);  // partial Fisher-Yates
    const auto pl = path_loss(s);
    VecchiaReml v(10, s.workspace.cell_m, s.workspace.width_m, s.workspace.height_m);
    for (std::size_t i = 0; i < n; ++i) v.add(positions[order[i]], power_db[order[i]], pl.log_term(positions[order[i]]));
    const CovarianceEstimate e = v.fit();
    f.params = {e.K_db, e.n_pl, e.xi_db, e.beta_m, e.omega_db};
    f.fit_samples = n;
  } else {
    AssessmentConfig a = s.assessment;  // the trend from the first max_trend_samples (bounded)
    ChannelPredictor pred(Grid(s.workspace), path_loss(s), a, std::nullopt);
    for (std::size_t i = 0; i < positions.size(); ++i) pred.add_sample_at(positions[i], power_db[i]);
    f.params = pred.params();
  }
  return f;
}

std::vector<PointPrediction> predict_channel(const Scenario& s, const std::vector<Point2>& positions,
                                             const std::vector<double>& power_db, const std::vector<Point2>& queries,
                                             bool true_params) {
  check_sizes(positions, power_db);
  AssessmentConfig a = s.assessment;
  a.max_trend_samples = std::max<int>(a.max_trend_samples, static_cast<int>(positions.size()));
  std::optional<ChannelParams> tp;
  if (true_params) tp = ChannelParams::from(s.channel);
  ChannelPredictor pred(Grid(s.workspace), path_loss(s), a, tp);
  for (std::size_t i = 0; i < positions.size(); ++i) pred.add_sample_at(positions[i], power_db[i]);
  const LinkModel link(s.channel);
  std::vector<PointPrediction> out(queries.size());
  std::vector<Prediction> p;
  for (std::size_t i = 0; i < queries.size(); ++i) {
    pred.predict(queries[i], {queries[i]}, p);
    out[i] = {p[0].mean_db, p[0].std_db, q_function((link.power_threshold_db() - p[0].mean_db) / p[0].std_db)};  // eq. 13
  }
  return out;
}

}  // namespace cas
