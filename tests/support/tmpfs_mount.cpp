/// @file
/// @brief TmpfsMount.
#include "tests/support/tmpfs_mount.h"

#include <cerrno>
#include <cstring>

#include <sys/mount.h>

namespace rf::test {

TmpfsMount::TmpfsMount(const std::filesystem::path& dir, const std::string& size) : mDir(dir) {
    mIsMounted = ::mount("tmpfs", dir.c_str(), "tmpfs", 0, ("size=" + size).c_str()) == 0;
    if (!mIsMounted) mError = std::strerror(errno);
}

TmpfsMount::~TmpfsMount() {
    if (mIsMounted && ::umount(mDir.c_str()) != 0) ::umount2(mDir.c_str(), MNT_DETACH);
}

} // namespace rf::test
