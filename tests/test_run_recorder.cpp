// RunRecorder (run.mcap): a function of the scenario and seed, the same bytes
// when continued after a restart, and the channels and counts documented in
// docs/watching.md. The reference reader checks the files in
// tests/tools/test_mcap.sh.
#include "run_recorder.hpp"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <string>

#include "cas/config.hpp"
#include "simulation.hpp"

namespace fs = std::filesystem;

namespace {

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

cas::Scenario paper(int steps) {
  return cas::load_scenario(std::string(CAS_SOURCE_DIR) + "/scenarios/paper.yaml", {"steps=" + std::to_string(steps)});
}

fs::path fresh(const std::string& name) {
  const auto dir = fs::temp_directory_path() / ("cas_recorder_test_" + std::to_string(::getpid())) / name;
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

// A whole run's recording in `dir`.
std::string record_run(const cas::Scenario& s, const fs::path& dir, bool streamed = true, bool worker = true) {
  cas::Simulation sim(s);
  cas::RunRecorder rec(dir, s, sim.emulator().field(), sim.base_station(), streamed, nullptr, true, worker);
  for (int k = 1; k <= s.steps; ++k) rec.record_step(sim.step(), sim.base_station());
  rec.finish();
  EXPECT_FALSE(fs::exists(dir / "run.mcap.part"));
  return slurp(dir / "run.mcap");
}

}  // namespace

TEST(RunRecorder, SameRunSameBytesOtherSeedOtherBytes) {
  const auto s = paper(12);
  const std::string a = record_run(s, fresh("a"));
  EXPECT_EQ(a, record_run(s, fresh("b")));
  // Held (cas_sim's way: written at the end), its steps made by the
  // recorder's low-priority worker and, what it left, by finish(); or all
  // by record_step.
  EXPECT_EQ(a, record_run(s, fresh("held"), /*streamed=*/false));
  EXPECT_EQ(a, record_run(s, fresh("held_inline"), /*streamed=*/false, /*worker=*/false));
  auto other = s;
  other.seed = 2;
  EXPECT_NE(a, record_run(other, fresh("c")));
}

// Deferred (cas_sim's overlapped run): steps kept and made when the caller
// has time (write_pending), past the budget at once, by a worker from the
// step after request_worker, the rest by release()'s thread or by finish():
// the same bytes however the work was shared.
TEST(RunRecorder, DeferredIsTheSameFileHoweverTheWorkIsShared) {
  const auto s = paper(30);
  const std::string expected = record_run(s, fresh("whole"));
  struct Way {
    const char* name;
    std::size_t budget;  // of kept inputs
    int pending_every;   // write_pending after every this many steps (0: never)
    bool release;
    int worker_after = 0;  // request_worker after this step (0: never)
  };
  const std::size_t all = cas::RunRecorder::kDeferBytes;
  for (const Way w : {Way{"kept", all, 0, false}, Way{"released", all, 0, true}, Way{"pending", all, 3, true},
                      Way{"over_budget", 20000, 0, true}, Way{"no_budget", 0, 0, false},
                      Way{"worker_later", all, 4, true, 10}, Way{"worker_later_unreleased", all, 0, false, 10},
                      Way{"worker_after_last", all, 0, true, 30}}) {
    const auto dir = fresh(w.name);
    cas::Simulation sim(s);
    cas::RunRecorder rec(dir, s, sim.emulator().field(), sim.base_station(), /*streamed=*/false, nullptr, true,
                         /*worker=*/false, /*defer=*/true);
    rec.set_defer_budget(w.budget);
    for (int k = 1; k <= s.steps; ++k) {
      rec.record_step(sim.step(), sim.base_station());
      if (w.pending_every && k % w.pending_every == 0) {
        EXPECT_EQ(rec.write_pending(), !w.worker_after || k <= w.worker_after) << w.name << " step " << k;
      }
      if (k == w.worker_after) rec.request_worker();
    }
    if (w.release) {
      rec.release();
      EXPECT_FALSE(rec.write_pending()) << w.name;  // the thread's now
      EXPECT_THROW(rec.record_step(cas::StepStatus{}, sim.base_station()), std::logic_error) << w.name;
    }
    rec.finish();
    EXPECT_EQ(slurp(dir / "run.mcap"), expected) << w.name;
  }
}

// A base station restarted from its checkpoint of step 5 continues the
// recording: with step 6 already in the file, with step 6 torn, and after
// the run was over and the file renamed.
TEST(RunRecorder, ContinuedAfterARestartIsTheSameFile) {
  const auto s = paper(10);
  const std::string expected = record_run(s, fresh("whole"));
  for (const std::string how : {"written", "torn", "finished"}) {
    const auto dir = fresh(how);
    cas::Simulation sim(s);
    std::optional<cas::RunRecorder> rec;
    rec.emplace(dir, s, sim.emulator().field(), sim.base_station());
    cas::StepStatus st6;
    for (int k = 1; k <= (how == "finished" ? s.steps : 6); ++k) {
      const auto st = sim.step();
      rec->record_step(st, sim.base_station(), true);
      if (k == 6) st6 = st;
    }
    if (how == "finished") {
      rec->finish();
      rec.reset();
      cas::RunRecorder again(dir, s, sim.base_station(), s.steps);  // the base station's record of the end: results written again
      again.finish();
    } else {
      rec.reset();  // killed
      if (how == "torn") fs::resize_file(dir / "run.mcap.part", fs::file_size(dir / "run.mcap.part") - 100);
      // The base station restored from its checkpoint of step 5 (a twin run
      // to step 5), then at step 6 again.
      cas::Simulation twin(s);
      for (int k = 1; k <= 5; ++k) twin.step();
      cas::RunRecorder again(dir, s, twin.base_station(), 5);
      again.record_step(st6, sim.base_station(), true);
      for (int k = 7; k <= s.steps; ++k) again.record_step(sim.step(), sim.base_station(), true);
      again.finish();
    }
    EXPECT_EQ(slurp(dir / "run.mcap"), expected) << how;
  }
}

TEST(RunRecorder, ResumeRefusesARecordingShorterThanTheCheckpoint) {
  const auto s = paper(10);
  const auto dir = fresh("short");
  cas::Simulation sim(s);
  {
    cas::RunRecorder rec(dir, s, sim.emulator().field(), sim.base_station());
    for (int k = 1; k <= 3; ++k) rec.record_step(sim.step(), sim.base_station(), true);
  }
  EXPECT_THROW(cas::RunRecorder(dir, s, sim.base_station(), 5), std::runtime_error);
  EXPECT_THROW(cas::RunRecorder(fresh("none"), s, sim.base_station(), 5), std::runtime_error);
}

TEST(RunRecorder, KeyframePeriodKeepsLargeGridsWithinTheBudget) {
  EXPECT_EQ(cas::RunRecorder::keyframe_period(paper(150)), 25u);  // 3600 cells x 150 steps: the default
  auto large = cas::load_scenario(std::string(CAS_SOURCE_DIR) + "/scenarios/large.yaml", {});
  // 10^6 cells: 2^21 / 10^6 = 2 whole maps fit, steps 1 and 150.
  EXPECT_EQ(cas::RunRecorder::keyframe_period(large), 150u);
  large.steps = 40;  // team_e2e's large case: steps 1 and 40
  EXPECT_EQ(cas::RunRecorder::keyframe_period(large), 40u);
  auto mid = paper(150);
  mid.workspace.width_m = mid.workspace.height_m = 200;  // 400 x 400 = 160 000 cells: 13 whole maps would fit, 7 are due
  EXPECT_EQ(cas::RunRecorder::keyframe_period(mid), 25u);
}

// A run that stops before its end (an exception, a step that throws): a
// held recording leaves no run.mcap.part behind; a streamed one (the base
// station's, continued by --resume) keeps it.
TEST(RunRecorder, UnfinishedHeldRecordingLeavesNothingStreamedKeepsItsPart) {
  const auto s = paper(6);
  for (const bool streamed : {false, true}) {
    const auto dir = fresh(streamed ? "cut_streamed" : "cut_held");
    {
      cas::Simulation sim(s);
      cas::RunRecorder rec(dir, s, sim.emulator().field(), sim.base_station(), streamed);
      for (int k = 1; k <= 3; ++k) rec.record_step(sim.step(), sim.base_station());
    }  // no finish()
    EXPECT_FALSE(fs::exists(dir / "run.mcap"));
    EXPECT_EQ(fs::exists(dir / "run.mcap.part"), streamed) << (streamed ? "streamed" : "held");
  }
}
