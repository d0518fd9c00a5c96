/// @file
/// @brief A tmpfs mounted for the scope of a test (to make a disk fill up), where the test may
/// mount one.
#pragma once

#include <filesystem>
#include <string>

namespace rf::test {

/// Mounts a tmpfs of `size` (mount's syntax: "1m") on `dir` for the scope of a test; unmounts on
/// every path out. Mounting needs privileges, so check isMounted() and skip the test if not.
class TmpfsMount {
public:
    TmpfsMount(const std::filesystem::path& dir, const std::string& size);
    ~TmpfsMount();
    TmpfsMount(const TmpfsMount&) = delete;
    TmpfsMount& operator=(const TmpfsMount&) = delete;
    bool isMounted() const { return mIsMounted; }
    /// Why mounting failed (strerror), or empty.
    const std::string& error() const { return mError; }

private:
    std::filesystem::path mDir;
    bool mIsMounted = false;
    std::string mError;
};

} // namespace rf::test
