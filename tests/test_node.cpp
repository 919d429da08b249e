// The parts of the DDS nodes that need no DDS: the stall watchdog.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <thread>

#include "cas_dds/node.hpp"

namespace {

using namespace std::chrono_literals;

TEST(StallWatchdog, EndsANodeWhoseLoopsStopWithStatus1AndSaysWhy) {
  EXPECT_EXIT(
      {
        cas_dds::init_logging("watchdog_test", false, false);  // stderr, as in the nodes
        cas_dds::start_stall_watchdog(0.3);
        std::this_thread::sleep_for(5s);  // a call that never returns
        std::exit(0);
      },
      ::testing::ExitedWithCode(1), "have not run for 0\\.[3-9] s");
}

TEST(StallWatchdog, ProgressKeepsItQuiet) {
  EXPECT_EXIT(
      {
        cas_dds::start_stall_watchdog(0.3);
        for (int i = 0; i < 15; ++i) {
          std::this_thread::sleep_for(100ms);
          (void)cas_dds::interrupted();  // polling counts as progress
        }
        std::exit(0);
      },
      ::testing::ExitedWithCode(0), "");
}

TEST(StallWatchdog, OffWhenTheLimitIsZero) {
  EXPECT_EXIT(
      {
        cas_dds::start_stall_watchdog(0.0);
        std::this_thread::sleep_for(1s);
        std::exit(0);
      },
      ::testing::ExitedWithCode(0), "");
}

// SIGSTOP for three times the limit, then SIGCONT: the stop is not a stall.
TEST(StallWatchdog, TimeStoppedDoesNotCount) {
  const pid_t child = ::fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    cas_dds::install_signal_handlers();
    cas_dds::start_stall_watchdog(0.5);
    const auto end = std::chrono::steady_clock::now() + 3s;
    while (std::chrono::steady_clock::now() < end) {
      cas_dds::note_progress();
      std::this_thread::sleep_for(20ms);
    }
    std::_Exit(0);
  }
  std::this_thread::sleep_for(300ms);
  ::kill(child, SIGSTOP);
  std::this_thread::sleep_for(1500ms);
  ::kill(child, SIGCONT);
  int status = 0;
  ASSERT_EQ(::waitpid(child, &status, 0), child);
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 0);
}

}  // namespace
