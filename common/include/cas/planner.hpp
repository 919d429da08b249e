// Motion planning (eqs. 12-15) and baselines, chosen by name through a registry.
//
// The robot evaluates candidate next cells (centres within d_max of the
// current one, staying put included, in a fixed row-major order). For the
// paper's strategy
//   J(c) = E[lambda](c) * (backlog + gain(c))                      (eq. 14)
//   E[lambda](c) = Q((P_TH - P^(c)) / delta(c))                     (eq. 13)
// where backlog = int KL(S_k) - int KL(S_kappa) and gain(c) the KL the
// robot's map gains by sensing from c. The argmax is taken on log J, since
// E[lambda] underflows far from the base station; ties go to the first
// candidate in the fixed order (eq. 15).
#pragma once

#include <functional>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "cas/config.hpp"
#include "cas/grid.hpp"

namespace cas {

struct PlanInput {
  const Grid* grid = nullptr;
  Cell current = 0;
  const std::vector<Cell>* candidates = nullptr;
  std::uint32_t robot = 0;
  std::uint32_t step = 0;  // the step being planned for
  std::uint64_t seed = 0;
  // Computed on demand (a strategy that does not need one never pays for it):
  // backlog + gain(c) >= 0 per candidate, and log E[lambda](c) per candidate.
  std::function<const std::vector<double>&()> sensing;
  std::function<const std::vector<double>&()> log_connect;
  // The sensing bracket of one candidate, and an upper bound on it for every
  // candidate: comm_aware evaluates the best-connected candidates first and
  // skips those whose bound cannot beat the best J found (same argmax).
  std::function<double(std::size_t)> sensing_one;
  double sensing_upper_bound = std::numeric_limits<double>::infinity();
  // For look-ahead planners (horizon_planner.hpp): the robot's information
  // sums S per cell, the poses sensed since its last kept message (whose
  // information the base station does not have yet), the run's length, and
  // log E[lambda] (eq. 13) at any cells, predicted from the current cell.
  const std::vector<double>* information = nullptr;
  const std::vector<Cell>* undelivered_poses = nullptr;
  std::uint32_t steps_total = 0;
  std::function<void(const std::vector<Cell>&, std::vector<double>&)> log_connect_at;
  // For planners written outside the library (robot_agent/callback_planner.hpp):
  // the eq. 13 prediction at each candidate, P^ and delta in dB (the values
  // log_connect is computed from), and the backlog of eq. 14,
  // int KL(S_k) - C_k, the part of the sensing bracket every candidate shares.
  std::function<void(std::vector<double>& mean_db, std::vector<double>& std_db)> predictions;
  double backlog = 0.0;
};

// A channel measurement the robot learns of: the a-priori survey (robot =
// kSurvey), its own link reports, and the other robots' when measurements are
// shared. `cell` is where the robot sensed and transmitted from at `step`.
struct ChannelObservation {
  static constexpr std::uint32_t kSurvey = 0xffffffffu;
  std::uint32_t robot = kSurvey;
  std::uint32_t step = 0;
  Cell cell = 0;
  double power_db = 0.0;
};

class Planner {
 public:
  virtual ~Planner() = default;
  // Index into *input.candidates of the next cell.
  virtual std::size_t choose(const PlanInput& input) = 0;
  // Called, in a fixed order, for every measurement the robot's predictor
  // receives; strategies that need no memory ignore it.
  virtual void observe(const ChannelObservation&) {}
};

using PlannerFactory =
    std::function<std::unique_ptr<Planner>(const Scenario&, const Grid&, std::uint32_t robot)>;

// Registry: the built-in strategies are comm_aware, sensing_only, comm_only,
// lawnmower, random and horizon (horizon_planner.hpp). Throws std::invalid_argument listing the known names.
std::unique_ptr<Planner> make_planner(const std::string& name, const Scenario& s, const Grid& g,
                                      std::uint32_t robot);
void register_planner(const std::string& name, PlannerFactory factory);

// Index of the first maximum (the fixed tie-break of eq. 15).
std::size_t first_argmax(const std::vector<double>& v);

}  // namespace cas
