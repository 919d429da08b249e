// expected_connectivity: how well the robots' eq. 13 predicted their own
// links (issue 25). Runs seeds FIRST..LAST of a scenario in process with a
// strategy and assessment.predictive; before every step copies each robot's
// predictor (a copy: the robot itself is not changed), and after it asks the
// copy for E[lambda] = Q((P_TH - P^) / delta) at the cell the robot moved to,
// the probability it acted on, beside whether that step's packet was kept.
//   expected_connectivity SCENARIO STRATEGY PREDICTIVE FIRST LAST
// Prints one JSON line: connected fraction, final error bound (means over the
// seeds), the robot-steps with E[lambda] >= 0.5, the fraction of them
// connected and their mean E[lambda] (equal if calibrated there), the
// robot-steps below 0.5 and the fraction of them connected, the mean
// E[lambda] (beside the connected fraction: calibration in the large), and
// the Brier score.
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "cas/channel.hpp"
#include "cas/config.hpp"
#include "cas/detection.hpp"
#include "simulation.hpp"

int main(int argc, char** argv) {
  if (argc != 6) {
    std::fprintf(stderr, "usage: expected_connectivity SCENARIO STRATEGY PREDICTIVE FIRST LAST\n");
    return 2;
  }
  try {
    cas::Scenario base = cas::load_scenario(argv[1]);
    base.planner.strategy = argv[2];
    base.assessment.predictive = argv[3];
    const int first = std::atoi(argv[4]), last = std::atoi(argv[5]);
    double connected = 0, final_bound = 0, expected_sum = 0, brier = 0, confident_expected = 0;
    long steps = 0, confident = 0, confident_kept = 0, doubtful = 0, doubtful_kept = 0;
    for (int seed = first; seed <= last; ++seed) {
      cas::Scenario s = base;
      s.seed = static_cast<std::uint64_t>(seed);
      cas::Simulation sim(s);
      const double p_th = cas::LinkModel(s.channel).power_threshold_db();
      const cas::Grid grid(s.workspace);
      double bound = 0, kept_steps = 0;
      for (int k = 0; k < s.steps; ++k) {
        std::vector<cas::ChannelPredictor> before;
        for (std::uint32_t i = 0; i < sim.robot_count(); ++i) before.push_back(sim.robot(i).predictor());
        const cas::StepStatus st = sim.step();
        bound = st.error_bound;
        for (const cas::TrajectoryRow& row : sim.base_station().last_rows()) {
          cas::ChannelPredictor& p = before.at(row.robot);
          const cas::Point2 q{row.x_m, row.y_m};
          const cas::Prediction pr = p.predict(q);
          const double e = cas::q_function((p_th - pr.mean_db) / pr.std_db);  // eq. 13
          expected_sum += e, brier += (e - row.connected) * (e - row.connected), ++steps;
          kept_steps += row.connected;
          if (e >= 0.5) ++confident, confident_kept += row.connected, confident_expected += e;
          else ++doubtful, doubtful_kept += row.connected;
        }
      }
      connected += kept_steps / (static_cast<double>(s.steps) * static_cast<double>(sim.robot_count()));
      final_bound += bound;
    }
    const double runs = last - first + 1;
    std::printf(
        "{\"scenario\": \"%s\", \"strategy\": \"%s\", \"predictive\": \"%s\", \"runs\": %.0f, \"connected_fraction\": "
        "%.4f, \"final_error_bound\": %.4f, \"robot_steps\": %ld, \"expected_connected\": %ld, "
        "\"expected_connected_and_was\": %.4f, \"mean_expected_when_expected\": %.4f, \"expected_lost\": %ld, \"expected_lost_but_connected\": %.4f, "
        "\"mean_expected\": %.4f, \"brier\": %.4f}\n",
        argv[1], argv[2], argv[3], runs, connected / runs, final_bound / runs, steps, confident,
        confident ? static_cast<double>(confident_kept) / confident : 0.0,
        confident ? confident_expected / static_cast<double>(confident) : 0.0, doubtful,
        doubtful ? static_cast<double>(doubtful_kept) / doubtful : 0.0, expected_sum / steps, brier / steps);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "expected_connectivity: %s\n", e.what());
    return 1;
  }
  return 0;
}
