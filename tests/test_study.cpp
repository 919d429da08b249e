// Studies (sim/study.hpp): sweep values, the cartesian product with common
// random numbers, resume, shards and their merge.
#include <gtest/gtest.h>

#include <cstdlib>
#include <nlohmann/json.hpp>

#include "cas/run_id.hpp"
#include "study.hpp"
#include "test_util.hpp"

namespace cas {
namespace {

namespace fs = std::filesystem;

using Values = std::vector<std::string>;

// A line of a CSV table without its last field (wall_seconds differs between runs).
std::string without_last_column(const std::string& text) {
  std::string out;
  std::size_t start = 0;
  while (start < text.size()) {
    const std::size_t end = text.find('\n', start);
    const std::string line = text.substr(start, end - start);
    out += line.substr(0, line.rfind(',')) + "\n";
    if (end == std::string::npos) break;
    start = end + 1;
  }
  return out;
}

StudySpec small_spec() {
  StudySpec spec;
  spec.base = test::paper_scenario();
  spec.base.steps = 6;
  spec.strategies = {"comm_aware", "lawnmower"};
  spec.runs = 3;
  return spec;
}

TEST(Study, SweepValuesAreYamlWithListsKeptWhole) {
  EXPECT_EQ(parse_sweep_values("k", "16,18,20"), (Values{"16", "18", "20"}));
  EXPECT_EQ(parse_sweep_values("k", "[16, 18]"), (Values{"16", "18"}));
  // Commas inside brackets do not split: two list values, either way, each
  // written as YAML flow text.
  EXPECT_EQ(parse_sweep_values("k", "[1,1],[2, 2]"), (Values{"[1, 1]", "[2, 2]"}));
  EXPECT_EQ(parse_sweep_values("k", "[[1,1],[2,2]]"), (Values{"[1, 1]", "[2, 2]"}));
  EXPECT_EQ(parse_sweep_values("k", "ml, 'a,b'"), (Values{"ml", "'a,b'"}));
  for (const char* bad : {"", "1,,2", "1,1", "[1,1]", "[", "~"}) {
    try {
      parse_sweep_values("channel.xi_db", bad);
      ADD_FAILURE() << "accepted '" << bad << "'";
    } catch (const ConfigError& e) {
      EXPECT_NE(std::string(e.what()).find("--sweep channel.xi_db="), std::string::npos) << e.what();
    }
  }
  EXPECT_EQ(parse_sweep("channel.snr_threshold_db=16,22").key, "channel.snr_threshold_db");
  for (const char* bad : {"seed=1,2", "planner.strategy=random,lawnmower", "name=a,b", "=1,2", "steps"})
    EXPECT_THROW(parse_sweep(bad), ConfigError) << bad;
}

TEST(Study, ShardsAreSlicesOfTheTaskList) {
  EXPECT_EQ(parse_shard("0/4").index, 0);
  EXPECT_EQ(parse_shard("3/4").count, 4);
  for (const char* bad : {"4/4", "1", "1/0", "-1/2", "a/2", "1/x"}) EXPECT_THROW(parse_shard(bad), ConfigError) << bad;
  ::unsetenv("SLURM_ARRAY_TASK_ID");
  ::setenv("JOB_COMPLETION_INDEX", "2", 1);
  EXPECT_EQ(parse_shard("auto/3").index, 2);
  ::setenv("SLURM_ARRAY_TASK_ID", "1", 1);  // Slurm first
  EXPECT_EQ(parse_shard("auto/3").index, 1);
  ::setenv("SLURM_ARRAY_TASK_ID", "3", 1);
  EXPECT_THROW(parse_shard("auto/3"), ConfigError);
  ::unsetenv("SLURM_ARRAY_TASK_ID");
  ::unsetenv("JOB_COMPLETION_INDEX");
  EXPECT_THROW(parse_shard("auto/3"), ConfigError);
  // Every task in exactly one shard.
  const Study st(small_spec());
  std::vector<int> seen(st.tasks(), 0);
  for (int i = 0; i < 4; ++i)
    for (const auto t : st.shard_tasks({i, 4})) ++seen[t];
  EXPECT_EQ(seen, std::vector<int>(st.tasks(), 1));
}

// Two keys, one of them a list: 2 x 2 points x 2 strategies, the first axis
// outermost, every point with the seeds 1, 2, 3.
TEST(Study, TwoKeysWithAListValueAreTheCartesianProduct) {
  StudySpec spec = small_spec();
  spec.axes = {parse_sweep("channel.snr_threshold_db=16,22"), parse_sweep("robots.0.start_m=[1,1],[5.5, 2]")};
  const Study st(spec);
  ASSERT_EQ(st.cells().size(), 8u);
  ASSERT_EQ(st.tasks(), 24u);
  EXPECT_EQ(st.cells()[0].label, "comm_aware@channel.snr_threshold_db=16@robots.0.start_m=[1,1]");
  EXPECT_EQ(st.cells()[3].label, "lawnmower@channel.snr_threshold_db=16@robots.0.start_m=[5.5,2]");
  EXPECT_EQ(st.cells()[4].values, (Values{"22", "[1, 1]"}));
  const Scenario s = st.scenario_of(3 * 3 + 2);  // cell 3, third seed
  EXPECT_EQ(s.channel.snr_threshold_db, 16.0);
  EXPECT_EQ(s.robots[0].start_m, (Point2{5.5, 2.0}));
  EXPECT_EQ(s.planner.strategy, "lawnmower");
  EXPECT_EQ(s.seed, 3u);
  EXPECT_EQ(s.name, "paper");
  for (std::size_t c = 0; c < st.cells().size(); ++c)  // common random numbers
    for (int i = 0; i < 3; ++i) EXPECT_EQ(st.seed_of(c * 3 + i), 1u + i);
  for (std::size_t t = 0; t < st.tasks(); ++t) EXPECT_EQ(st.run_hash(t), scenario_hash(st.scenario_of(t))) << t;
  EXPECT_EQ(st.run_dir(23), fs::path("runs/lawnmower@channel.snr_threshold_db=22@robots.0.start_m=[5.5,2]/seed-3"));
  // The same study, written again, has the same hash; any change another.
  EXPECT_EQ(Study(spec).hash(), st.hash());
  EXPECT_EQ(Study::from_manifest(st.manifest_json(), "study.json").hash(), st.hash());
  StudySpec other = spec;
  other.axes[1] = parse_sweep("robots.0.start_m=[1,1],[5.5, 3]");
  EXPECT_NE(Study(other).difference(st).find("sweep:"), std::string::npos) << Study(other).difference(st);
}

TEST(Study, ABadKeyOrValueFailsNamingIt) {
  auto fails_with = [](const std::string& sweep, const std::string& want) {
    StudySpec spec = small_spec();
    spec.axes = {parse_sweep(sweep)};
    try {
      Study st(spec);
      ADD_FAILURE() << sweep << " accepted";
    } catch (const ConfigError& e) {
      EXPECT_NE(std::string(e.what()).find(want), std::string::npos) << e.what();
    }
  };
  fails_with("channel.snr_threshold=16,22", "channel.snr_threshold");
  fails_with("channel.snr_threshold_db=16,abc", "--sweep channel.snr_threshold_db=abc");
  fails_with("robots.0.start_m=[1,1],[99,99]", "--sweep robots.0.start_m=[99, 99]");
  // A lawnmower whose lanes are under a cell apart at one point.
  fails_with("planner.lane_spacing_m=1,0.1", "--strategy lawnmower");
}

TEST(Study, ResumesOnlyWhatIsMissingAndRefusesAnotherStudy) {
  const auto dir = test::temp_dir("study_resume");
  const Study st(small_spec());
  prepare_study_folder(st, dir);
  StudyOptions o;
  o.jobs = 2;
  EXPECT_EQ(run_study(st, dir, o).ran, 6u);
  const auto first = collect_runs(st, {dir});
  write_study_tables(st, first, dir);
  const std::string runs_csv = test::read_file(dir / "runs.csv");
  const std::string aggregate = test::read_file(dir / "aggregate.csv");
  EXPECT_EQ(run_study(st, dir, o).ran, 0u);
  // A run with a torn summary, one of another scenario and one whose
  // scenario.yaml is torn run again.
  fs::remove(dir / st.run_dir(1) / "summary.json");
  std::string other = test::read_file(dir / st.run_dir(4) / "summary.json");
  other.replace(other.find(scenario_hash(st.scenario_of(4))), 16, "0123456789abcdef");
  std::ofstream(dir / st.run_dir(4) / "summary.json", std::ios::binary) << other;
  // A run's scenario.yaml (written without fsync) lost to a power failure.
  std::ofstream(dir / st.run_dir(5) / "scenario.yaml", std::ios::binary | std::ios::trunc) << "name: pap";
  EXPECT_EQ(missing_tasks(st, dir, {}), (std::vector<std::size_t>{1, 4, 5}));
  const StudyOutcome again = run_study(st, dir, o);
  EXPECT_EQ(again.ran, 3u);
  EXPECT_EQ(again.skipped, 3u);
  write_study_tables(st, collect_runs(st, {dir}), dir);
  EXPECT_EQ(test::read_file(dir / "aggregate.csv"), aggregate);
  EXPECT_EQ(without_last_column(test::read_file(dir / "runs.csv")), without_last_column(runs_csv));
  // Another study into the same folder: refused, naming the difference.
  StudySpec more = small_spec();
  more.runs = 4;
  try {
    prepare_study_folder(Study(more), dir);
    ADD_FAILURE() << "another study accepted";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("runs: 3 there, 4 here"), std::string::npos) << e.what();
  }
  StudySpec snr = small_spec();
  snr.base.channel.snr_threshold_db = 16;
  try {
    prepare_study_folder(Study(snr), dir);
    ADD_FAILURE() << "another scenario accepted";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("snr_threshold_db: 22' there, '  snr_threshold_db: 16' here"),
              std::string::npos)
        << e.what();
  }
  fs::remove_all(dir);
}

TEST(Study, ShardsMergeIntoTheTablesOfOneMachineAndAMissingOrDuplicatedShardIsRefused) {
  const auto dir = test::temp_dir("study_merge");
  StudySpec spec = small_spec();
  spec.axes = {parse_sweep("channel.snr_threshold_db=[16, 22]")};
  const Study st(spec);
  StudyOptions o;
  prepare_study_folder(st, dir / "whole");
  run_study(st, dir / "whole", o);
  write_study_tables(st, collect_runs(st, {dir / "whole"}), dir / "whole");
  std::vector<fs::path> shards;
  for (int i = 0; i < 3; ++i) {
    shards.push_back(dir / ("shard-" + std::to_string(i)));
    prepare_study_folder(st, shards.back());
    o.shard = {i, 3};
    EXPECT_EQ(run_study(st, shards.back(), o).ran, 4u);
  }
  std::vector<RunRecord> records;
  const Study merged = merge_shards(shards, dir / "merged", &records);
  write_study_tables(merged, records, dir / "merged");
  EXPECT_EQ(test::read_file(dir / "merged" / "aggregate.csv"), test::read_file(dir / "whole" / "aggregate.csv"));
  EXPECT_EQ(test::read_file(dir / "merged" / "aggregate.md"), test::read_file(dir / "whole" / "aggregate.md"));
  EXPECT_EQ(without_last_column(test::read_file(dir / "merged" / "runs.csv")),
            without_last_column(test::read_file(dir / "whole" / "runs.csv")));
  EXPECT_TRUE(fs::exists(dir / "merged" / st.run_dir(11) / "metrics.csv"));
  // The merged folder is a complete study: resuming it runs nothing.
  EXPECT_EQ(run_study(st, dir / "merged", {}).ran, 0u);
  auto refused = [&](const std::vector<fs::path>& given, const std::string& want) {
    try {
      merge_shards(given, dir / "refused");
      ADD_FAILURE() << "merge accepted";
    } catch (const ConfigError& e) {
      EXPECT_NE(std::string(e.what()).find(want), std::string::npos) << e.what();
    }
    EXPECT_FALSE(fs::exists(dir / "refused"));  // nothing written
  };
  // Shard 1 missing: its 4 runs (tasks 1, 4, 7, 10) are named.
  refused({shards[0], shards[2]}, "4 of 12 runs missing");
  refused({shards[0], shards[2]}, st.run_dir(1).string());
  refused({shards[0], shards[2]}, "shard 1/3 not given");
  fs::remove_all(shards[2] / st.run_dir(2));  // a shard cut short
  refused({shards[0], shards[1], shards[2]}, "shard 2/3 incomplete (run it again: it resumes)");
  o.shard = {2, 3};
  EXPECT_EQ(run_study(st, shards[2], o).ran, 1u);
  // Shard 1 given twice, or a shard with the whole study.
  refused({shards[0], shards[1], shards[2], shards[1]}, "4 runs found twice: " + st.run_dir(1).string());
  refused({shards[0], shards[1], shards[2], dir / "whole"}, "12 runs found twice");
  // A shard of another study.
  StudySpec other = spec;
  other.runs = 2;
  prepare_study_folder(Study(other), dir / "other");
  refused({shards[0], shards[1], dir / "other"}, "is of another study");
  fs::remove_all(dir);
}

}  // namespace
}  // namespace cas
