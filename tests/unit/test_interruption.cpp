// common/core/interruption.hpp: the installed check stops long calls, only from its own thread.
#include <thread>

#include <gtest/gtest.h>

#include "common/core/error.hpp"
#include "common/core/interruption.hpp"

namespace {

bool always_stop() { return true; }
bool never_stop() { return false; }

struct Uninstall {
  ~Uninstall() { mlsr::set_interruption_check(nullptr); }
};

TEST(Interruption, NoCheckInstalledNeverStops) {
  mlsr::set_interruption_check(nullptr);
  EXPECT_NO_THROW(mlsr::check_interruption());
}

TEST(Interruption, AStopRequestThrowsTheInterruptedError) {
  Uninstall u;
  mlsr::set_interruption_check(&never_stop);
  EXPECT_NO_THROW(mlsr::check_interruption());
  mlsr::set_interruption_check(&always_stop);
  try {
    mlsr::check_interruption();
    FAIL() << "no error";
  } catch (const mlsr::Error& e) {
    EXPECT_STREQ(e.what(), mlsr::interrupted_message);
    EXPECT_EQ(e.kind(), mlsr::ErrorKind::bad_input);
  }
}

TEST(Interruption, OtherThreadsAreNotAsked) {
  Uninstall u;
  mlsr::set_interruption_check(&always_stop);
  bool threw = false;
  std::thread other([&] {
    try {
      mlsr::check_interruption();
    } catch (const mlsr::Error&) {
      threw = true;
    }
  });
  other.join();
  EXPECT_FALSE(threw);
  EXPECT_THROW(mlsr::check_interruption(), mlsr::Error);
}

}  // namespace
