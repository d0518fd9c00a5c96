/// @file
/// @brief AtomicFile: nothing under the final name until commit, abandoned writes leave no trace,
/// positioned writes, replacement, disk full; the size and CRC-32C summed as the bytes are written.
#include "engine/atomic_file.h"

#include "engine/errors.h"
#include "engine/params.h"
#include "engine/spill.h"
#include "tests/support/temp_dir.h"
#include "tests/support/tmpfs_mount.h"

#include <catch2/catch.hpp>

#include <algorithm>
#include <random>

#include <fcntl.h>
#include <unistd.h>

namespace {

using rf::AtomicFile;
namespace fs = std::filesystem;
using rf::test::TmpfsMount;

std::vector<std::string> fileNames(const fs::path& dir) {
    std::vector<std::string> names;
    for (const auto& entry : fs::directory_iterator(dir)) names.push_back(entry.path().filename());
    std::sort(names.begin(), names.end());
    return names;
}

void write(AtomicFile& file, const std::string& text) { file.write(text.data(), text.size()); }

} // namespace

TEST_CASE("atomic file is absent under its final name until commit, then holds exactly what was "
          "written",
          "[engine][atomic]") {
    rf::test::TempDir dir("atomic");
    const fs::path path = dir / "out.bin";
    AtomicFile file(path);
    CHECK(file.finalPath() == path);
    CHECK(file.tempPath() == dir / (".out.bin.rf-tmp." + std::to_string(::getpid())));
    CHECK(fs::exists(file.tempPath()));
    write(file, "hello ");
    write(file, "world");
    CHECK_FALSE(fs::exists(path));
    file.commit();
    CHECK(rf::test::readFileBytes(path) == "hello world");
    CHECK(fileNames(dir.path()) == std::vector<std::string>{"out.bin"});
    CHECK_THROWS_AS(file.commit(), std::logic_error);
    CHECK_THROWS_AS(write(file, "more"), std::logic_error);
}

TEST_CASE("atomic file abandoned by an exception leaves the existing final file untouched and no "
          "temporary",
          "[engine][atomic]") {
    rf::test::TempDir dir("atomic");
    const fs::path path = dir / "scan.pfm";
    rf::test::writeFileBytes(path, "old bytes");
    try {
        AtomicFile file(path);
        write(file, std::string(10000, 'n'));
        throw std::runtime_error("operator failed mid-write");
    } catch (const std::runtime_error& e) {
        CHECK(std::string(e.what()) == "operator failed mid-write");
    }
    CHECK(rf::test::readFileBytes(path) == "old bytes");
    CHECK(fileNames(dir.path()) == std::vector<std::string>{"scan.pfm"});
}

TEST_CASE("atomic file writeAt fills a resized file at absolute offsets and write appends after "
          "the end",
          "[engine][atomic]") {
    rf::test::TempDir dir("atomic");
    const fs::path path = dir / "rows.bin";
    AtomicFile file(path);
    file.resize(100);
    file.writeAt(50, "abc", 3);
    file.writeAt(0, "Z", 1);
    write(file, "xyz");        // after the resized end, not after the last writeAt
    file.writeAt(110, "!", 1); // beyond the end: the gap reads as zeros
    write(file, "?");
    file.commit();

    std::string expected(112, '\0');
    expected[0] = 'Z';
    expected.replace(50, 3, "abc");
    expected.replace(100, 3, "xyz");
    expected[110] = '!';
    expected[111] = '?';
    CHECK(rf::test::readFileBytes(path) == expected);
}

TEST_CASE("atomic file resize can shrink, and write then continues from the new size",
          "[engine][atomic]") {
    rf::test::TempDir dir("atomic");
    const fs::path path = dir / "f";
    AtomicFile file(path);
    write(file, "0123456789");
    file.resize(4);
    write(file, "ab");
    file.commit();
    CHECK(rf::test::readFileBytes(path) == "0123ab");
}

TEST_CASE("atomic file commit replaces an existing file and creates missing parent directories",
          "[engine][atomic]") {
    rf::test::TempDir dir("atomic");
    const fs::path nested = dir / "a" / "b" / "metrics.json";
    rf::writeFileAtomically(nested, "{}\n");
    CHECK(rf::test::readFileBytes(nested) == "{}\n");

    const fs::path path = dir / "out.txt";
    rf::test::writeFileBytes(path, std::string(5000, 'o'));
    rf::writeFileAtomically(path, "new");
    CHECK(rf::test::readFileBytes(path) == "new");
    rf::writeFileAtomically(path, "");
    CHECK(rf::test::readFileBytes(path).empty());
    CHECK(fileNames(dir.path()) == std::vector<std::string>{"a", "out.txt"});
}

TEST_CASE("atomic file under a path whose parent is a regular file fails naming the path",
          "[engine][atomic]") {
    rf::test::TempDir dir("atomic");
    rf::test::writeFileBytes(dir / "plain", "x");
    const fs::path path = dir / "plain" / "out.bin";
    CHECK_THROWS_WITH(AtomicFile(path), Catch::StartsWith(path.string() + ": cannot create"));
    CHECK(fileNames(dir.path()) == std::vector<std::string>{"plain"});
}

TEST_CASE("atomic file on a full disk reports the path and the missing bytes, publishes nothing "
          "and leaves no temporary (when tmpfs can be mounted)",
          "[engine][atomic]") {
    rf::test::TempDir dir("atomic");
    TmpfsMount mount(dir.path(), "1m");
    if (!mount.isMounted()) {
        WARN("not run: cannot mount a tmpfs on " << dir.path() << ": " << mount.error());
        return;
    }
    const fs::path path = dir / "big.pfm";
    rf::test::writeFileBytes(path, "old final");
    {
        std::string contents(2 << 20, '\0');
        std::mt19937 rng(1);
        for (auto& c : contents) c = static_cast<char>(rng() & 0xFF);
        AtomicFile file(path);
        try {
            write(file, contents);
            FAIL("writing 2 MiB to a 1 MiB tmpfs did not throw");
        } catch (const rf::RuntimeError& e) {
            const std::string message = e.what();
            INFO(message);
            CHECK(message.rfind(path.string() + ": cannot write " + rf::formatBytes(2 << 20) +
                                    " at offset 0: ",
                                0) == 0);
            CHECK_THAT(message, Catch::Contains("No space left on device: needed "));
            CHECK_THAT(message, Catch::Contains(" more bytes"));
            CHECK_THAT(message, Catch::Contains("free disk space"));
        }
        CHECK_THROWS_AS(file.commit(), std::logic_error);
        CHECK(rf::test::readFileBytes(path) == "old final");
    }
    CHECK(rf::test::readFileBytes(path) == "old final");
    CHECK(fileNames(dir.path()) == std::vector<std::string>{"big.pfm"});
    rf::writeFileAtomically(path, "fits now");
    CHECK(rf::test::readFileBytes(path) == "fits now");
}

TEST_CASE("atomic file appends another file's bytes, copied by the kernel or, across file "
          "systems, through a buffer, and names a source shorter than asked",
          "[engine][atomic]") {
    rf::test::TempDir dir("atomic");
    std::string contents(3 << 20, '\0');
    std::mt19937 rng(7);
    for (auto& c : contents) c = static_cast<char>(rng() & 0xFF);
    const auto appendAndRead = [&](const fs::path& source) {
        rf::test::writeFileBytes(source, contents);
        const int fd = ::open(source.c_str(), O_RDONLY | O_CLOEXEC);
        REQUIRE(fd >= 0);
        const fs::path path = dir / ("out-" + source.filename().string());
        {
            AtomicFile file(path);
            write(file, "head:");
            file.appendFrom(fd, contents.size(), source);
            write(file, ":tail");
            file.commit();
        }
        ::close(fd);
        return rf::test::readFileBytes(path);
    };
    // The same file system: copy_file_range.
    CHECK(appendAndRead(dir / "same.bin") == "head:" + contents + ":tail");
    // Another file system (a tmpfs, when one can be mounted): EXDEV, then the buffered copy.
    rf::test::TempDir other("atomic_src");
    TmpfsMount mount(other.path(), "8m");
    if (mount.isMounted())
        CHECK(appendAndRead(other / "other.bin") == "head:" + contents + ":tail");
    else
        WARN("not run: the cross-file-system copy: cannot mount a tmpfs on " << other.path()
                                                                               << ": " << mount.error());

    const fs::path shortSource = dir / "short.bin";
    rf::test::writeFileBytes(shortSource, "12345");
    const int fd = ::open(shortSource.c_str(), O_RDONLY | O_CLOEXEC);
    REQUIRE(fd >= 0);
    {
        AtomicFile file(dir / "short-out.bin");
        CHECK_THROWS_WITH(file.appendFrom(fd, 10, shortSource),
                          Catch::Contains(shortSource.string() + " ends after 5 of the 10 bytes"));
    }
    ::close(fd);
    CHECK_FALSE(fs::exists(dir / "short-out.bin"));
}

TEST_CASE("atomic file knows its size and CRC-32C as written: appends, a header written into "
          "room left by resize, and bytes appended from another file with their CRC",
          "[engine][atomic]") {
    rf::test::TempDir dir("atomic");
    std::string body(300000, '\0');
    std::mt19937 rng(3);
    for (auto& c : body) c = static_cast<char>(rng() & 0xFF);
    const fs::path source = dir / "faces.bin";
    rf::test::writeFileBytes(source, body);
    const int fd = ::open(source.c_str(), O_RDONLY | O_CLOEXEC);
    REQUIRE(fd >= 0);
    const fs::path path = dir / "mesh.ply";
    AtomicFile file(path);
    CHECK(file.content() == rf::FileContent{.exists = true, .size = 0, .crc32c = 0});
    file.resize(16);  // room for a header of 16 bytes
    CHECK_FALSE(file.content().has_value());  // a hole is not written bytes
    write(file, "vertices...");
    file.appendFrom(fd, body.size(), source, rf::crc32c(body.data(), body.size()));
    write(file, "tail");
    file.writeAt(0, "header: 16 bytes", 16);
    ::close(fd);
    const std::optional<rf::FileContent> written = file.content();
    REQUIRE(written.has_value());
    CHECK(file.commit() == written);
    // What reading the published file back gives.
    CHECK(rf::fileContent(path) == *written);
    CHECK(rf::test::readFileBytes(path) == "header: 16 bytesvertices..." + body + "tail");
}

TEST_CASE("atomic file's content is unknown after an overwrite, a shrink, a hole left unwritten "
          "or bytes appended without their CRC, and stays so",
          "[engine][atomic]") {
    rf::test::TempDir dir("atomic");
    const fs::path source = dir / "part.bin";
    rf::test::writeFileBytes(source, "0123456789");
    const int fd = ::open(source.c_str(), O_RDONLY | O_CLOEXEC);
    REQUIRE(fd >= 0);
    const auto unknownAfter = [&](const std::string& name, auto&& change) {
        AtomicFile file(dir / name);
        write(file, "abcdefgh");
        REQUIRE(file.content().has_value());
        change(file);
        const bool isUnknown = !file.content().has_value();
        write(file, "more");
        return isUnknown && !file.content().has_value() && !file.commit().has_value();
    };
    CHECK(unknownAfter("overwrite", [](AtomicFile& f) { f.writeAt(2, "XY", 2); }));
    CHECK(unknownAfter("overlap", [](AtomicFile& f) { f.writeAt(6, "XYZW", 4); }));
    CHECK(unknownAfter("shrink", [](AtomicFile& f) { f.resize(4); }));
    CHECK(unknownAfter("hole", [](AtomicFile& f) { f.writeAt(20, "far", 3); }));
    CHECK(unknownAfter("no crc", [&](AtomicFile& f) { f.appendFrom(fd, 10, source); }));
    ::close(fd);
    // The files themselves are whatever was written; only the sum is left to a reader.
    CHECK(rf::test::readFileBytes(dir / "overwrite") == "abXYefghmore");
}

TEST_CASE("atomic file: commitExceptDirectory publishes the file, and syncDirectory names the "
          "file when its directory cannot be fsync'd",
          "[engine][atomic]") {
    rf::test::TempDir dir("atomic");
    const fs::path path = dir / "a.bin";
    AtomicFile file(path);
    write(file, "bytes");
    const std::optional<rf::FileContent> content = file.commitExceptDirectory();
    CHECK(rf::test::readFileBytes(path) == "bytes");
    CHECK(content == rf::fileContent(path));
    CHECK_NOTHROW(rf::syncDirectory(dir.path(), path));
    try {
        rf::syncDirectory(dir / "gone", path);
        FAIL("a missing directory was fsync'd");
    } catch (const rf::RuntimeError& e) {
        CHECK_THAT(e.what(), Catch::Contains(path.string()) && Catch::Contains("gone"));
    }
}
