// The command-line contract of cas_sim and cas_channel: flags, output files
// and columns, exit status 2 with a clear message (and nothing written) on bad
// input.
#include <gtest/gtest.h>

#include <fstream>
#include <nlohmann/json.hpp>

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
  ja.erase("wall_seconds"), jb.erase("wall_seconds");  // the one field that may differ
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
  EXPECT_EQ(std::count(r.output.begin(), r.output.end(), '\n'), 1 + 38);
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

}  // namespace
}  // namespace cas
