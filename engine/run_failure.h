/// @file
/// @brief How a run stops early: the first failure's message (later ones are dropped: the first
/// is the cause, the rest its consequences), whether it was a corrupt spill block or checkpoint
/// (the CLI then retries once from the journal), and whether the run is aborting (no job starts,
/// no unit is journaled any more). Not thread-safe: the scheduler's lock guards it, and every
/// part that fails a run writes here instead of calling back into the loop.
#pragma once

#include <string>

namespace rf {

class RunFailure {
public:
    /// The run aborts; `message` becomes the run's error unless an earlier one is kept.
    void fail(const std::string& message) {
        if (mError.empty()) mError = message;
        mIsAborting = true;
    }
    /// The same for a corrupt spill block or checkpoint: only the first failure says what the
    /// run's error is, so only a first one makes the run a spill corruption.
    void failCorrupt(const std::string& message) {
        if (mError.empty()) mIsSpillCorrupt = true;
        fail(message);
    }
    /// The run's error if it has none yet, without aborting: for failures once no job runs any
    /// more (run-end finishers, the journal's last sync).
    void note(const std::string& message) {
        if (mError.empty()) mError = message;
    }

    bool isAborting() const { return mIsAborting; }
    bool hasError() const { return !mError.empty(); }
    const std::string& error() const { return mError; }
    bool isSpillCorrupt() const { return mIsSpillCorrupt; }

private:
    std::string mError;
    bool mIsAborting = false;
    bool mIsSpillCorrupt = false;
};

} // namespace rf
