/// @file
/// @brief fileIdentity and fileContent.
#include "engine/file_identity.h"

#include "engine/spill.h"

#include <sys/stat.h>

#include <cstdio>
#include <vector>

namespace rf {

std::string fileIdentity(const std::filesystem::path& path) {
    std::error_code ec;
    const std::string absolute = std::filesystem::absolute(path, ec).lexically_normal().string();
    struct stat st {};
    if (::stat(path.c_str(), &st) != 0) return absolute + " missing";
    const long long mtime = static_cast<long long>(st.st_mtim.tv_sec) * 1000000000LL + st.st_mtim.tv_nsec;
    return absolute + " size=" + std::to_string(st.st_size) + " mtime=" + std::to_string(mtime);
}

FileContent fileContent(const std::filesystem::path& path) {
    FileContent out;
    std::FILE* f = std::fopen(path.c_str(), "rb");
    if (!f) return out;
    std::vector<char> buffer(1 << 20);
    std::uint32_t crc = 0;
    std::uint64_t size = 0;
    while (true) {
        const std::size_t n = std::fread(buffer.data(), 1, buffer.size(), f);
        crc = crc32c(buffer.data(), n, crc);
        size += n;
        if (n < buffer.size()) break;
    }
    const bool failed = std::ferror(f) != 0;
    std::fclose(f);
    if (failed) return out;
    out.exists = true;
    out.size = size;
    out.crc32c = crc;
    return out;
}

std::string fileStamp(const std::filesystem::path& path) {
    struct stat st {};
    if (::stat(path.c_str(), &st) != 0) return "";
    const auto ns = [](const timespec& t) {
        return std::to_string(static_cast<long long>(t.tv_sec) * 1000000000LL + t.tv_nsec);
    };
    return "size=" + std::to_string(st.st_size) + " mtime=" + ns(st.st_mtim) +
           " ctime=" + ns(st.st_ctim) + " inode=" + std::to_string(st.st_ino) +
           " device=" + std::to_string(st.st_dev);
}

} // namespace rf
