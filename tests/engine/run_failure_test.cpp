/// @file
/// @brief RunFailure: the first failure is the run's error, and only a first corrupt spill makes
/// the run a spill corruption.
#include "engine/run_failure.h"

#include <catch2/catch.hpp>

using namespace rf;

TEST_CASE("run failure: the first message is kept and the run aborts", "[engine][failure]") {
    RunFailure failure;
    CHECK_FALSE(failure.isAborting());
    CHECK_FALSE(failure.hasError());
    failure.fail("node 'a' (x): first");
    failure.fail("node 'b' (y): second");
    CHECK(failure.isAborting());
    CHECK(failure.error() == "node 'a' (x): first");
    CHECK_FALSE(failure.isSpillCorrupt());
}

TEST_CASE("run failure: a corrupt spill after another failure does not make the run a spill "
          "corruption",
          "[engine][failure]") {
    RunFailure first;
    first.failCorrupt("spill: offset 8: bad CRC");
    CHECK(first.isSpillCorrupt());
    CHECK(first.isAborting());

    RunFailure later;
    later.fail("node 'a' (x): broken");
    later.failCorrupt("spill: offset 8: bad CRC");
    CHECK_FALSE(later.isSpillCorrupt());
    CHECK(later.error() == "node 'a' (x): broken");
}

TEST_CASE("run failure: a note sets the error without aborting, and never replaces one",
          "[engine][failure]") {
    RunFailure failure;
    failure.note("journal: sync failed");
    CHECK(failure.hasError());
    CHECK_FALSE(failure.isAborting());
    failure.note("later");
    CHECK(failure.error() == "journal: sync failed");
}
