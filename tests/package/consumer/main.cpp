// Loads an installed scenario and runs a few steps of the single-process simulator.
#include <cas/config.hpp>
#include <cas/simulation.hpp>
#include <cstdio>

int main(int argc, char** argv) {
  if (argc != 2) return 2;
  cas::Simulation sim(cas::load_scenario(argv[1], {"steps=10"}));
  cas::StepStatus st;
  for (int k = 0; k < 10; ++k) st = sim.step();
  std::printf("consumer: step %u of %zu robots, error bound %.6f\n", st.step, sim.robot_count(), st.error_bound);
  return st.step == 10 ? 0 : 1;
}
