/// @file
/// @brief A fuzz input as a file that lives in memory (memfd), for readers that take a path:
/// they then read it through their own open/pread code, as on a real disk, and nothing touches
/// the file system.
#pragma once

#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <cstdio>
#include <string>

#include <sys/mman.h>
#include <unistd.h>

namespace rf::fuzz {

class MemoryFile {
public:
    MemoryFile(const std::uint8_t* data, std::size_t size) {
        mFd = ::memfd_create("rangeflow-fuzz", MFD_CLOEXEC);
        if (mFd < 0) die("memfd_create");
        std::size_t done = 0;
        while (done < size) {
            const ssize_t n = ::write(mFd, data + done, size - done);
            if (n <= 0) die("write");
            done += static_cast<std::size_t>(n);
        }
        mPath = "/proc/self/fd/" + std::to_string(mFd);
    }
    ~MemoryFile() { ::close(mFd); }
    MemoryFile(const MemoryFile&) = delete;
    MemoryFile& operator=(const MemoryFile&) = delete;

    /// A path every open() of this process resolves to the file.
    const std::string& path() const { return mPath; }

private:
    [[noreturn]] static void die(const char* what) {
        // Not an input's fault: stop the run rather than report a finding.
        std::perror(what);
        std::abort();
    }

    int mFd = -1;
    std::string mPath;
};

} // namespace rf::fuzz
