/// @file
/// @brief WorkDirLock: flock, then say who we are.
#include "engine/work_lock.h"

#include "engine/errors.h"

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstring>
#include <ctime>
#include <string>

namespace rf {

WorkDirLock::WorkDirLock(const std::filesystem::path& workDir) {
    std::error_code ec;
    std::filesystem::create_directories(workDir, ec);
    const std::filesystem::path path = workDir / "lock";
    mFd = ::open(path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
    if (mFd < 0)
        throw RuntimeError("work directory '" + workDir.string() + "': cannot open " +
                           path.string() + ": " + std::strerror(errno));
    if (::flock(mFd, LOCK_EX | LOCK_NB) != 0) {
        const int error = errno;
        char holder[128] = {};
        const ssize_t n = ::pread(mFd, holder, sizeof holder - 1, 0);
        ::close(mFd);
        mFd = -1;
        if (error != EWOULDBLOCK)
            throw RuntimeError("work directory '" + workDir.string() + "': cannot lock " +
                               path.string() + ": " + std::strerror(error));
        std::string who = n > 0 ? std::string(holder, static_cast<std::size_t>(n)) : "";
        while (!who.empty() && (who.back() == '\n' || who.back() == ' ')) who.pop_back();
        throw RuntimeError("work directory '" + workDir.string() +
                           "' is in use by another rangeflow run" +
                           (who.empty() ? "" : " (" + who + ")") +
                           "; wait for it to finish, or give this run its own --work");
    }
    const std::time_t now = std::time(nullptr);
    char when[32] = {};
    std::strftime(when, sizeof when, "%Y-%m-%d %H:%M:%S", std::localtime(&now));
    const std::string who = "pid " + std::to_string(::getpid()) + ", started " + when + "\n";
    if (::ftruncate(mFd, 0) != 0 || ::pwrite(mFd, who.data(), who.size(), 0) < 0) {
        // Only the message suffers; the lock itself is held.
    }
}

WorkDirLock::~WorkDirLock() {
    if (mFd >= 0) ::close(mFd);  // closing drops the flock
}

} // namespace rf
