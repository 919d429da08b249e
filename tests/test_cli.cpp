// The command-line contract of cas_sim and cas_channel: flags, output files
// and columns, exit status 2 with a clear message (and nothing written) on bad
// input.
#include <gtest/gtest.h>

#include <fstream>
#include <nlohmann/json.hpp>

#include "cas/run_id.hpp"
#include "test_util.hpp"

namespace cas {
namespace {

using test::kChannel;
using test::kPaper;
using test::kSim;
using test::run_command;

void write(const std::filesystem::path& p, const std::string& text) {
  std::ofstream(p, std::ios::binary) << text;
}

TEST(CasSim, WritesTheThreeFilesAndIsDeterministic) {
  const auto dir = test::temp_dir("cli_sim");
  auto a = run_command(kSim + " --scenario " + kPaper + " --steps 40 --seed 3 --out " + (dir / "a").string());
  ASSERT_EQ(a.status, 0) << a.output;
  auto b = run_command(kSim + " --scenario " + kPaper + " --steps 40 --seed 3 --out " + (dir / "b").string());
  ASSERT_EQ(b.status, 0) << b.output;
  for (const char* f : {"metrics.csv", "trajectories.csv"})
    EXPECT_EQ(test::read_file(dir / "a" / f), test::read_file(dir / "b" / f)) << f;
  auto ja = nlohmann::json::parse(test::read_file(dir / "a" / "summary.json"));
  auto jb = nlohmann::json::parse(test::read_file(dir / "b" / "summary.json"));
  EXPECT_EQ(ja["seed"], 3);
  EXPECT_EQ(ja["steps"], 40);
  EXPECT_EQ(ja["strategy"], "comm_aware");
  EXPECT_GE(ja["wall_seconds"].get<double>(), 0.0);
  // The fields that may differ: the time, and argv (here --out differs).
  ja.erase("wall_seconds"), jb.erase("wall_seconds"), ja.erase("argv"), jb.erase("argv");
  EXPECT_EQ(ja, jb);
  auto c = run_command(kSim + " --scenario " + kPaper + " --steps 40 --seed 4 --out " + (dir / "c").string());
  ASSERT_EQ(c.status, 0) << c.output;
  EXPECT_NE(test::read_file(dir / "a" / "trajectories.csv"), test::read_file(dir / "c" / "trajectories.csv"));
  std::filesystem::remove_all(dir);
}

TEST(CasSim, SetAndStrategyFlags) {
  const auto dir = test::temp_dir("cli_set");
  auto r = run_command(kSim + " --scenario " + kPaper + " --steps 3 --strategy lawnmower --set workspace.cell_m=0.25" +
                       " --set robots.0.start_m=[1,1] --out " + dir.string());
  ASSERT_EQ(r.status, 0) << r.output;
  auto j = nlohmann::json::parse(test::read_file(dir / "summary.json"));
  EXPECT_EQ(j["strategy"], "lawnmower");
  const std::string traj = test::read_file(dir / "trajectories.csv");
  EXPECT_NE(traj.find("\n1,0,1.125,1.125,"), std::string::npos) << traj.substr(0, 200);
  std::filesystem::remove_all(dir);
}

TEST(CasSim, DefaultOutputFolderIsScenarioDashSeed) {
  const auto dir = test::temp_dir("cli_default");
  auto r = run_command("cd " + dir.string() + " && " + kSim + " --scenario " + kPaper + " --steps 2 --seed 9");
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_TRUE(std::filesystem::exists(dir / "results" / "paper-9" / "summary.json"));
  std::filesystem::remove_all(dir);
}

TEST(CasSim, BadScenarioExitsTwoAndWritesNothing) {
  const auto dir = test::temp_dir("cli_bad");
  write(dir / "bad.yaml", "seed: 1\nworkspace:\n  width_m: 30\n  height_m: 30\n  cell_m: -1\n");
  auto r = run_command(kSim + " --scenario " + (dir / "bad.yaml").string() + " --out " + (dir / "out").string());
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.output.find("bad.yaml:5"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("workspace.cell_m"), std::string::npos) << r.output;
  EXPECT_FALSE(std::filesystem::exists(dir / "out"));

  r = run_command(kSim + " --scenario " + kPaper + " --strategy teleport --out " + (dir / "out").string());
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.output.find("comm_aware"), std::string::npos) << r.output;
  EXPECT_FALSE(std::filesystem::exists(dir / "out"));

  r = run_command(kSim + " --scenario " + (dir / "missing.yaml").string() + " --out " + (dir / "out").string());
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.output.find("missing.yaml"), std::string::npos) << r.output;

  r = run_command(kSim + " --scenario " + kPaper + " --steps 0 --out " + (dir / "out").string());
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.output.find("steps"), std::string::npos) << r.output;

  r = run_command(kSim + " --scenario " + kPaper + " --bogus-flag");
  EXPECT_EQ(r.status, 2);
  EXPECT_FALSE(std::filesystem::exists(dir / "out"));
  std::filesystem::remove_all(dir);
}

TEST(CasSim, DumpsTheObjective) {
  const auto dir = test::temp_dir("cli_dump");
  auto r = run_command(kSim + " --scenario " + kPaper + " --steps 20 --dump-objective 1:10 --out " + dir.string());
  ASSERT_EQ(r.status, 0) << r.output;
  const std::string t = test::read_file(dir / "objective_1_10.csv");
  EXPECT_EQ(t.substr(0, t.find('\n')), "x_m,y_m,comm,sensing,current");
  EXPECT_GT(std::count(t.begin(), t.end(), '\n'), 100);
  r = run_command(kSim + " --scenario " + kPaper + " --steps 20 --dump-objective 5:10 --out " + (dir / "x").string());
  EXPECT_EQ(r.status, 2);
  std::filesystem::remove_all(dir);
}

TEST(CasSim, WritesMapsAndFieldForFigures) {
  const auto dir = test::temp_dir("cli_maps");
  auto r = run_command(kSim + " --scenario " + kPaper + " --steps 5 --quiet --out " + dir.string());
  ASSERT_EQ(r.status, 0) << r.output;
  const std::string maps = test::read_file(dir / "maps.csv"), field = test::read_file(dir / "field.csv");
  EXPECT_EQ(maps.substr(0, maps.find('\n')), "x_m,y_m,truth,fused,error_bound");
  EXPECT_EQ(std::count(maps.begin(), maps.end(), '\n'), 1 + 3600);
  EXPECT_EQ(field.substr(0, field.find('\n')), "x_m,y_m,path_loss_db,shadowing_db,multipath_db,power_db");
  const auto j = nlohmann::json::parse(test::read_file(dir / "summary.json"));
  EXPECT_DOUBLE_EQ(j["power_threshold_db"].get<double>(), -58.0);
  r = run_command(kSim + " --scenario " + kPaper + " --steps 5 --quiet --no-maps --out " + (dir / "n").string());
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_FALSE(std::filesystem::exists(dir / "n" / "maps.csv"));
  std::filesystem::remove_all(dir);
}

TEST(CasSim, MonteCarloRunsAndAggregates) {
  const auto dir = test::temp_dir("cli_mc");
  auto r = run_command(kSim + " --scenario " + kPaper + " --steps 20 --runs 3 --strategy comm_aware,random --out " +
                       dir.string());
  ASSERT_EQ(r.status, 0) << r.output;
  const std::string agg = test::read_file(dir / "aggregate.csv");
  EXPECT_EQ(agg.substr(0, agg.find(',', agg.find(',') + 1)), "strategy,runs");
  EXPECT_NE(agg.find("\ncomm_aware,3,"), std::string::npos) << agg;
  EXPECT_NE(agg.find("\nrandom,3,"), std::string::npos) << agg;
  for (int seed = 1; seed <= 3; ++seed)
    EXPECT_TRUE(std::filesystem::exists(dir / "runs" / "random" / ("seed-" + std::to_string(seed)) / "summary.json"));
  EXPECT_NE(r.output.find("| comm_aware | 3 |"), std::string::npos) << r.output;
  // A list needs --runs; an unknown name in the list is a bad argument.
  r = run_command(kSim + " --scenario " + kPaper + " --strategy comm_aware,random --out " + (dir / "x").string());
  EXPECT_EQ(r.status, 2);
  r = run_command(kSim + " --scenario " + kPaper + " --runs 2 --strategy comm_aware,warp --out " + (dir / "x").string());
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.output.find("warp"), std::string::npos) << r.output;
  EXPECT_FALSE(std::filesystem::exists(dir / "x"));
  std::filesystem::remove_all(dir);
}

TEST(CasChannel, FieldFitPredict) {
  const auto dir = test::temp_dir("cli_channel");
  const auto field = dir / "field.csv";
  auto r = run_command(kChannel + " field --scenario " + kPaper + " --seed 5 --out " + field.string());
  ASSERT_EQ(r.status, 0) << r.output;
  std::ifstream in(field);
  std::string line;
  std::getline(in, line);
  EXPECT_EQ(line, "x_m,y_m,path_loss_db,shadowing_db,multipath_db,power_db");
  // Every 7th cell becomes a sample (514 samples), the next cells the queries.
  std::string samples = "x_m,y_m,power_db\n", queries = "x_m,y_m\n";
  int n = 0, rows = 0;
  while (std::getline(in, line)) {
    ++rows;
    std::vector<std::string> f;
    std::stringstream ss(line);
    for (std::string x; std::getline(ss, x, ',');) f.push_back(x);
    ASSERT_EQ(f.size(), 6u);
    if (n % 7 == 0) samples += f[0] + "," + f[1] + "," + f[5] + "\n";
    if (n % 97 == 1) queries += f[0] + "," + f[1] + "\n";
    ++n;
  }
  EXPECT_EQ(rows, 3600);
  write(dir / "s.csv", samples);
  write(dir / "q.csv", queries);
  r = run_command(kChannel + " fit --scenario " + kPaper + " --samples " + (dir / "s.csv").string());
  ASSERT_EQ(r.status, 0) << r.output;
  const auto j = nlohmann::json::parse(r.output);
  for (const char* k : {"K_db", "n_pl", "xi_db", "beta_m", "omega_db"}) EXPECT_TRUE(j.contains(k)) << k;
  EXPECT_NEAR(j["K_db"].get<double>(), -40, 4);
  EXPECT_NEAR(j["n_pl"].get<double>(), 2, 0.4);
  r = run_command(kChannel + " predict --scenario " + kPaper + " --samples " + (dir / "s.csv").string() + " --query " +
                  (dir / "q.csv").string() + " --true-params");
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_EQ(r.output.substr(0, r.output.find('\n')), "x_m,y_m,mean_db,std_db,p_connected");
  // The table (header and 38 rows), then on standard error what it used.
  const auto used = r.output.find("cas_channel: predict used");
  ASSERT_NE(used, std::string::npos) << r.output;
  EXPECT_EQ(std::count(r.output.begin(), r.output.begin() + static_cast<std::ptrdiff_t>(used), '\n'), 1 + 38);
  EXPECT_NE(r.output.find("given: --true-params", used), std::string::npos) << r.output;
  std::filesystem::remove_all(dir);
}

// Issue 25: the one minimum (5 samples at distinct cells) of fit and predict,
// refused with exit 2 and one message below it; what predict used (the
// parameters, P_TH) and the flags that set the threshold and the noise.
TEST(CasChannel, SmallSamplesThresholdAndWhatPredictUsed) {
  const auto dir = test::temp_dir("cli_channel_small");
  const std::vector<std::string> rows{"3.25,4.75,-55.1", "20.25,6.75,-63.0", "9.75,25.25,-61.2", "27.75,22.25,-66.4",
                                      "14.25,11.75,-50.3"};
  write(dir / "q.csv", "x_m,y_m\n15.25,16.25\n");
  const std::string q = " --query " + (dir / "q.csv").string();
  for (std::size_t n = 3; n <= 5; ++n) {
    std::string text = "x_m,y_m,power_db\n";
    for (std::size_t i = 0; i < n; ++i) text += rows[i] + "\n";
    // One cell read twice more: repeats are one site, not more samples.
    text += rows[0] + "\n" + rows[0] + "\n";
    write(dir / "s.csv", text);
    const std::string smp = " --samples " + (dir / "s.csv").string();
    for (const std::string& cmd : {"fit --scenario " + kPaper + smp, "predict --scenario " + kPaper + smp + q}) {
      const auto r = run_command(kChannel + " " + cmd);
      if (n < 5) {
        EXPECT_EQ(r.status, 2) << cmd << "\n" << r.output;
        EXPECT_NE(r.output.find("at least 5 samples at distinct cells are needed, got " + std::to_string(n) + " (of " +
                                std::to_string(n + 2) + " samples)"),
                  std::string::npos)
            << r.output;
        EXPECT_EQ(std::count(r.output.begin(), r.output.end(), '\n'), 1) << r.output;  // one message
      } else {
        EXPECT_EQ(r.status, 0) << cmd << "\n" << r.output;
      }
    }
  }
  const std::string smp = " --samples " + (dir / "s.csv").string();
  auto r = run_command(kChannel + " fit --scenario " + kPaper + smp);
  ASSERT_EQ(r.status, 0) << r.output;
  const auto j = nlohmann::json::parse(r.output);
  EXPECT_EQ(j["samples"], 7);
  EXPECT_EQ(j["sites"], 5);
  EXPECT_NEAR(j["repeat_noise_db"].get<double>(), 0.0, 1e-12);  // the repeats are equal
  for (const char* k : {"xi_db", "beta_m", "omega_db"}) {
    const auto ci = j[std::string(k) + "_ci95"];
    EXPECT_LT(ci[0].get<double>(), j[k].get<double>()) << k;
    EXPECT_GT(ci[1].get<double>(), j[k].get<double>()) << k;
  }
  EXPECT_GT(j["K_db_sd"].get<double>(), 0.0);
  // The paper's threshold by default, then set by flags.
  r = run_command(kChannel + " predict --scenario " + kPaper + smp + q);
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("P_TH -58 dB = noise_db -80 + snr_threshold_db 22"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("ml estimate"), std::string::npos) << r.output;
  const auto p_of = [](const std::string& out) {
    const std::string row = out.substr(out.find('\n') + 1, out.find('\n', out.find('\n') + 1) - out.find('\n') - 1);
    return std::stod(row.substr(row.rfind(',') + 1));
  };
  const double p_default = p_of(r.output);
  r = run_command(kChannel + " predict --scenario " + kPaper + smp + q + " --threshold-db -40");
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("P_TH -40 dB = noise_db -80 + snr_threshold_db 40"), std::string::npos) << r.output;
  EXPECT_LT(p_of(r.output), p_default);  // a higher threshold: less likely connected
  r = run_command(kChannel + " predict --scenario " + kPaper + smp + q + " --noise-db -90 --snr-threshold-db 10");
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("P_TH -80 dB = noise_db -90 + snr_threshold_db 10"), std::string::npos) << r.output;
  r = run_command(kChannel + " predict --scenario " + kPaper + smp + q + " --predictive posterior");
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("integrated over its posterior"), std::string::npos) << r.output;
  r = run_command(kChannel + " predict --scenario " + kPaper + smp + q + " --predictive bayes");
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find("assessment.predictive"), std::string::npos) << r.output;
  r = run_command(kChannel + " predict --scenario " + kPaper + smp + q + " --threshold-db x");
  EXPECT_EQ(r.status, 2) << r.output;
  // No scenario file: --base-station (the workspace of whole cells around
  // the points, the defaults otherwise) gives the paper scenario's fit, the
  // same base station and cells.
  const auto with_file = run_command(kChannel + " fit --scenario " + kPaper + smp);
  const auto without = run_command(kChannel + " fit --base-station 15,15" + smp);
  ASSERT_EQ(without.status, 0) << without.output;
  EXPECT_EQ(nlohmann::json::parse(without.output), nlohmann::json::parse(with_file.output));
  r = run_command(kChannel + " predict --base-station 15,15 --noise-db -80 --threshold-db -58" + smp + q);
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_EQ(p_of(r.output), p_default);
  for (const std::string& bad : {" fit" + smp, " fit --base-station 15" + smp, " fit --base-station 15,15 --scenario " +
                                    kPaper + smp, " fit --scenario " + kPaper + " --cell-m 1" + smp}) {
    r = run_command(kChannel + bad);
    EXPECT_EQ(r.status, 2) << bad << "\n" << r.output;
    EXPECT_EQ(std::count(r.output.begin(), r.output.end(), '\n'), 1) << r.output;
  }
  std::filesystem::remove_all(dir);
}

TEST(CasChannel, BadInputsExitTwo) {
  const auto dir = test::temp_dir("cli_channel_bad");
  write(dir / "s.csv", "x_m,y_m,power_db\n1,1,-50\n2,2,oops\n");
  auto r = run_command(kChannel + " fit --scenario " + kPaper + " --samples " + (dir / "s.csv").string());
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.output.find("s.csv:3"), std::string::npos) << r.output;
  write(dir / "s.csv", "x,y,p\n1,1,-50\n");
  r = run_command(kChannel + " fit --scenario " + kPaper + " --samples " + (dir / "s.csv").string());
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.output.find("x_m"), std::string::npos) << r.output;
  write(dir / "s.csv", "x_m,y_m,power_db\n1,1,-50\n2,2,-51\n90,2,-52\n");
  r = run_command(kChannel + " fit --scenario " + kPaper + " --samples " + (dir / "s.csv").string());
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.output.find("outside"), std::string::npos) << r.output;
  r = run_command(kChannel + " frobnicate");
  EXPECT_EQ(r.status, 2);
  r = run_command(kChannel + " field --scenario " + kPaper);
  EXPECT_EQ(r.status, 2);  // --out is required
  std::filesystem::remove_all(dir);
}

// --- provenance and studies (issue 21) -------------------------------------------

nlohmann::json read_json(const std::filesystem::path& p) { return nlohmann::json::parse(test::read_file(p)); }

// summary.json of two runs of one scenario: equal but for how they were run.
void expect_same_summary(const std::filesystem::path& a, const std::filesystem::path& b) {
  auto ja = read_json(a), jb = read_json(b);
  for (auto* j : {&ja, &jb}) j->erase("wall_seconds"), j->erase("argv");
  EXPECT_EQ(ja, jb) << a << " vs " << b;
}

TEST(CasSim, EveryResultsFolderRecordsItsScenarioAndARunFromItRepeatsTheRun) {
  const auto dir = test::temp_dir("cli_provenance");
  const std::string args = " --steps 12 --seed 3 --strategy lawnmower --set channel.snr_threshold_db=16";
  auto r = run_command(kSim + " --scenario " + kPaper + args + " --quiet --out " + (dir / "a").string());
  ASSERT_EQ(r.status, 0) << r.output;
  const auto j = read_json(dir / "a" / "summary.json");
  EXPECT_EQ(j["argv"].back(), (dir / "a").string());
  EXPECT_NE(std::find(j["argv"].begin(), j["argv"].end(), "channel.snr_threshold_db=16"), j["argv"].end());
  EXPECT_TRUE(j["version"].is_string() && !j["version"].get<std::string>().empty());
  const std::string yaml = test::read_file(dir / "a" / "scenario.yaml");
  EXPECT_EQ(yaml.substr(0, 12), "name: paper\n");
  EXPECT_NE(yaml.find("snr_threshold_db: 16"), std::string::npos);
  EXPECT_NE(yaml.find("strategy: lawnmower"), std::string::npos);
  EXPECT_EQ(j["scenario_hash"], hex64(fnv1a64(yaml)));
  // --describe prints the same YAML.
  r = run_command(kSim + " --scenario " + kPaper + args + " --describe 2>/dev/null");
  ASSERT_EQ(r.status, 0);
  EXPECT_EQ(r.output, yaml);
  r = run_command(kSim + " --scenario " + (dir / "a" / "scenario.yaml").string() + " --quiet --out " +
                  (dir / "b").string());
  ASSERT_EQ(r.status, 0) << r.output;
  for (const char* f : {"metrics.csv", "trajectories.csv", "maps.csv", "field.csv", "scenario.yaml"})
    EXPECT_EQ(test::read_file(dir / "a" / f), test::read_file(dir / "b" / f)) << f;
  expect_same_summary(dir / "a" / "summary.json", dir / "b" / "summary.json");
  std::filesystem::remove_all(dir);
}

// A Monte Carlo entry with planner keys: its run folder's scenario.yaml holds
// them, and a single run from it gives the same files.
TEST(CasSim, AMonteCarloEntryWithPlannerKeysRerunsFromItsScenarioYaml) {
  const auto dir = test::temp_dir("cli_mc_rerun");
  auto r = run_command(kSim + " --scenario " + kPaper + " --runs 2 --steps 6 --set channel.snr_threshold_db=18" +
                       " --strategy comm_aware,horizon:connect_weight=30:steps=2 --quiet --out " + (dir / "mc").string());
  ASSERT_EQ(r.status, 0) << r.output;
  const auto run = dir / "mc" / "runs" / "horizon:connect_weight=30:steps=2" / "seed-2";
  const std::string yaml = test::read_file(run / "scenario.yaml");
  EXPECT_NE(yaml.find("connect_weight: 30"), std::string::npos) << yaml;
  EXPECT_NE(yaml.find("seed: 2"), std::string::npos);
  r = run_command(kSim + " --scenario " + (run / "scenario.yaml").string() + " --quiet --out " + (dir / "one").string());
  ASSERT_EQ(r.status, 0) << r.output;
  for (const char* f : {"metrics.csv", "trajectories.csv", "scenario.yaml"})
    EXPECT_EQ(test::read_file(run / f), test::read_file(dir / "one" / f)) << f;
  expect_same_summary(run / "summary.json", dir / "one" / "summary.json");
  // montecarlo.json: the command with the override (once dropped), argv, version, hash.
  const auto mc = read_json(dir / "mc" / "montecarlo.json");
  EXPECT_NE(mc["command"].get<std::string>().find("--set channel.snr_threshold_db=18"), std::string::npos) << mc;
  EXPECT_TRUE(mc["argv"].is_array());
  EXPECT_TRUE(mc["version"].is_string());
  EXPECT_EQ(mc["scenario_hash"], hex64(fnv1a64(test::read_file(dir / "mc" / "scenario.yaml"))));
  std::filesystem::remove_all(dir);
}

TEST(CasSim, ASweepWithABadKeyOrValueFailsBeforeAnyRun) {
  const auto dir = test::temp_dir("cli_sweep_bad");
  for (const std::string sweep : {"channel.snr_treshold_db=16,22", "channel.snr_threshold_db=16,x",
                                   "robots.0.start_m=[1,1],[1]", "seed=1,2"}) {
    const auto r = run_command(kSim + " --scenario " + kPaper + " --runs 2 --sweep '" + sweep + "' --out " +
                               (dir / "out").string());
    EXPECT_EQ(r.status, 2) << sweep << ": " << r.output;
    EXPECT_NE(r.output.find(sweep.substr(0, sweep.find('='))), std::string::npos) << r.output;
    EXPECT_FALSE(std::filesystem::exists(dir / "out")) << sweep;
  }
  std::filesystem::remove_all(dir);
}

// Killed (SIGKILL) in the middle of its fourth run, the study started again
// runs what is missing and ends with the same tables as an uninterrupted one.
TEST(CasSim, AStudyKilledMidRunResumesToTheSameTables) {
  const auto dir = test::temp_dir("cli_kill");
  const std::string study = kSim + " --scenario " + kPaper + " --runs 3 --steps 8 --strategy comm_aware,random" +
                            " --sweep 'robots.0.start_m=[[1, 1], [2, 2]]' --jobs 2 --quiet --out ";
  auto r = run_command(study + (dir / "whole").string());
  ASSERT_EQ(r.status, 0) << r.output;
  r = run_command("CAS_TEST_KILL_IN_RUN=3:4 " + study + (dir / "killed").string());
  EXPECT_NE(r.status, 0) << r.output;
  EXPECT_FALSE(std::filesystem::exists(dir / "killed" / "aggregate.csv"));
  r = run_command(study + (dir / "killed").string() + " 2>&1 | cat");
  ASSERT_EQ(r.status, 0) << r.output;
  for (const char* f : {"aggregate.csv", "aggregate.md", "study.json", "scenario.yaml"})
    EXPECT_EQ(test::read_file(dir / "whole" / f), test::read_file(dir / "killed" / f)) << f;
  r = run_command("cut -d, -f1-20 " + (dir / "whole" / "runs.csv").string() + " | sed 's/,[^,]*$//'");
  const std::string whole = r.output;
  r = run_command("cut -d, -f1-20 " + (dir / "killed" / "runs.csv").string() + " | sed 's/,[^,]*$//'");
  EXPECT_EQ(whole, r.output);
  // Another study into that folder is refused, naming the difference.
  r = run_command(kSim + " --scenario " + kPaper + " --runs 4 --steps 8 --strategy comm_aware,random" +
                  " --sweep 'robots.0.start_m=[[1, 1], [2, 2]]' --out " + (dir / "killed").string());
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.output.find("runs: 3 there, 4 here"), std::string::npos) << r.output;
  std::filesystem::remove_all(dir);
}

TEST(CasSim, MergeRefusesAMissingShard) {
  const auto dir = test::temp_dir("cli_merge");
  const std::string study = kSim + " --scenario " + kPaper + " --runs 2 --steps 4 --strategy comm_aware,random --quiet";
  for (int i = 0; i < 2; ++i) {
    const auto r = run_command(study + " --shard " + std::to_string(i) + "/2 --out " + (dir / std::to_string(i)).string());
    ASSERT_EQ(r.status, 0) << r.output;
  }
  auto r = run_command(kSim + " merge --out " + (dir / "m").string() + " " + (dir / "0").string());
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.output.find("2 of 4 runs missing"), std::string::npos) << r.output;
  r = run_command(kSim + " merge --quiet --out " + (dir / "m").string() + " " + (dir / "0").string() + " " +
                  (dir / "1").string());
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_TRUE(std::filesystem::exists(dir / "m" / "aggregate.csv"));
  EXPECT_EQ(read_json(dir / "m" / "montecarlo.json")["runs"], 4);
  std::filesystem::remove_all(dir);
}

// Progress: on a terminal one line rewritten in place and ended by a newline
// before the table; redirected, nothing for a short study and a line at most
// every 10 s for a long one, with the size and estimated time first.
TEST(CasSim, StudyProgressOnATerminalAndInALog) {
  const auto dir = test::temp_dir("cli_progress");
  const std::string study = kSim + " --scenario " + kPaper + " --runs 30 --jobs 2";
  if (run_command("command -v script").status == 0) {
    const auto r = run_command("CAS_TOOLS_DIR=/nonexistent script -qfec \"" + study + " --out " +
                               (dir / "tty").string() + "\" /dev/null");
    ASSERT_EQ(r.status, 0) << r.output;
    const auto last = r.output.find("run 30/30 ");
    ASSERT_NE(last, std::string::npos) << r.output;
    EXPECT_NE(r.output.rfind("\r\033[K", last), std::string::npos);
    const std::string line = r.output.substr(last, r.output.find('\n', last) - last);
    EXPECT_NE(line.find("runs/s  elapsed "), std::string::npos) << line;
    EXPECT_NE(line.find("ETA 0 s"), std::string::npos) << line;
    EXPECT_GT(r.output.find("| strategy |"), last);  // the table after the line's newline
  }
  auto r = run_command(study + " --out " + (dir / "log").string() + " 2>&1 >/dev/null | grep -c '^run ' || true");
  EXPECT_EQ(r.output, "0\n");  // a short study: no line
  r = run_command(study + " --quiet --out " + (dir / "quiet").string() + " | wc -c");
  EXPECT_EQ(r.output, "0\n");
  // A long study (4000 runs, about 3 min on 2 cores; killed after 12 s):
  // its size and estimate first, then one line at 10 s.
  r = run_command("timeout -s KILL 12 " + kSim + " --scenario " + kPaper + " --runs 4000 --jobs 1 --out " +
                  (dir / "long").string() + " 2>&1 | cat");
  EXPECT_NE(r.output.find("study of 4000 runs (1 point x 1 strategy x 4000 seeds): about "), std::string::npos)
      << r.output;
  std::size_t lines = 0;
  for (std::size_t p = 0; (p = r.output.find("\nrun ", p)) != std::string::npos; ++p) ++lines;
  EXPECT_EQ(lines, 1u) << r.output;
  EXPECT_NE(r.output.find("/4000 "), std::string::npos) << r.output;
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace cas
