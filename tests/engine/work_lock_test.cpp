/// @file
/// @brief WorkDirLock: one holder at a time, the holder named, free again once released.
#include "engine/errors.h"
#include "engine/work_lock.h"
#include "tests/support/temp_dir.h"

#include <catch2/catch.hpp>

#include <unistd.h>

#include <optional>

using namespace rf;

TEST_CASE("a work directory lock refuses a second holder, names the first, and frees on release",
          "[engine][lock]") {
    test::TempDir dir("rflock");
    const auto work = dir / "work";
    std::optional<WorkDirLock> first(std::in_place, work);
    CHECK(std::filesystem::exists(work / "lock"));
    try {
        WorkDirLock second(work);
        FAIL("a second lock on the same directory was granted");
    } catch (const RuntimeError& e) {
        const std::string message = e.what();
        CHECK_THAT(message, Catch::Contains("work directory '" + work.string() +
                                            "' is in use by another rangeflow run (pid " +
                                            std::to_string(::getpid()) + ", started "));
        CHECK_THAT(message, Catch::Contains("give this run its own --work"));
    }
    first.reset();
    CHECK_NOTHROW(WorkDirLock(work));
}
