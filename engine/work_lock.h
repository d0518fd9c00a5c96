/// @file
/// @brief One run per work directory: an exclusive flock on `<work>/lock`, held for the run. The
/// kernel drops it when the process ends in any way (SIGKILL, power cut of the process tree), so
/// a dead run never leaves the directory stuck; the file keeps the holder's pid and start time
/// only to say who holds it.
#pragma once

#include <filesystem>

namespace rf {

class WorkDirLock {
public:
    /// Creates the directory if needed and takes the lock.
    /// @throw RuntimeError "work directory 'DIR' is in use by another rangeflow run (pid N,
    /// started T); ..." if another process holds it, or naming the path on an I/O error.
    explicit WorkDirLock(const std::filesystem::path& workDir);
    ~WorkDirLock();
    WorkDirLock(const WorkDirLock&) = delete;
    WorkDirLock& operator=(const WorkDirLock&) = delete;

private:
    int mFd = -1;
};

} // namespace rf
