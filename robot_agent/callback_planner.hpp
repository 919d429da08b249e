// A planner written outside the library (the Python module's planner=fn): a
// strategy that hands each planning step's candidates (the cells of eq. 15,
// in their fixed order) with both parts of eq. 14 and the prediction of
// eq. 13 to a function, and moves to the candidate it picks. The built-in
// strategies never go through it.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "cas/grid.hpp"
#include "cas/planner.hpp"

namespace cas {

// One planning step, as the function sees it. The pointers are valid during
// the call only.
struct CandidateView {
  std::uint32_t robot = 0;
  std::uint32_t step = 0;         // the step being planned for (2..steps_total)
  std::uint32_t steps_total = 0;  // the run's length
  const Grid* grid = nullptr;
  Cell current = 0;                                  // where the robot is
  const std::vector<Cell>* candidates = nullptr;     // eq. 15's candidates, staying put included
  const std::vector<double>* mean_db = nullptr;      // P^(c), eq. 13
  const std::vector<double>* std_db = nullptr;       // delta(c), eq. 13
  const std::vector<double>* log_connect = nullptr;  // log E[lambda](c) = log Q((P_TH - P^) / delta), eq. 13
  const std::vector<double>* sensing = nullptr;      // backlog + gain(c): the bracket of eq. 14 (>= 0)
  double backlog = 0.0;                              // int KL(S_k) - C_k (eq. 14), shared by every candidate
  const std::vector<double>* information = nullptr;  // the robot's information sum S per cell
};

// Returns an index into *view.candidates.
using CandidateChooser = std::function<std::size_t(const CandidateView&)>;

// An index out of range: what() names the robot, the step and the index.
class PlannerChoiceError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Each robot's planner calls `choose` once per planning step (from step 2
// on), from the thread that runs the robot. Exceptions of `choose` pass
// through.
std::unique_ptr<Planner> make_callback_planner(CandidateChooser choose);

}  // namespace cas
