/// @file
/// @brief A fresh directory for one test, removed when the test ends.
#pragma once

#include <filesystem>
#include <string>

namespace rf::test {

class TempDir {
public:
    /// Creates a unique directory under $TMPDIR (or /tmp) named after `tag`.
    explicit TempDir(const std::string& tag = "rftest");
    ~TempDir();
    TempDir(const TempDir&) = delete;
    TempDir& operator=(const TempDir&) = delete;
    const std::filesystem::path& path() const { return mPath; }
    std::filesystem::path operator/(const std::string& name) const { return mPath / name; }

private:
    std::filesystem::path mPath;
};

/// Whole file as bytes (for exact comparisons). @throw std::runtime_error if unreadable.
std::string readFileBytes(const std::filesystem::path& path);
/// Writes bytes to a file (test fixtures).
void writeFileBytes(const std::filesystem::path& path, const std::string& bytes);

} // namespace rf::test
