/// @file
/// @brief SpillFile: round trips across segments, corruption and truncation sweeps, segment
/// deletion, counters, concurrency, disk full; CRC-32C vectors.
#include "engine/spill.h"

#include "engine/errors.h"
#include "tests/support/temp_dir.h"
#include "tests/support/tmpfs_mount.h"

#include <catch2/catch.hpp>

#include <algorithm>
#include <fstream>
#include <random>
#include <set>
#include <thread>

#include <fcntl.h>
#include <unistd.h>

namespace {

using rf::SpillBlockRef;
using rf::SpillFile;
using Bytes = std::vector<std::byte>;
namespace fs = std::filesystem;
using rf::test::TmpfsMount;

Bytes randomBytes(std::size_t size, std::uint64_t seed) {
    std::mt19937_64 rng(seed);
    Bytes out(size);
    for (auto& b : out) b = static_cast<std::byte>(rng() & 0xFF);
    return out;
}

Bytes rampBytes(std::size_t size) {
    Bytes out(size);
    for (std::size_t i = 0; i < size; ++i) out[i] = static_cast<std::byte>((i * 7) % 251);
    return out;
}

std::vector<std::string> fileNames(const fs::path& dir) {
    std::vector<std::string> names;
    if (!fs::exists(dir)) return names;
    for (const auto& entry : fs::directory_iterator(dir)) names.push_back(entry.path().filename());
    std::sort(names.begin(), names.end());
    return names;
}

void patchByte(const fs::path& path, std::uint64_t offset, unsigned char value) {
    const int fd = ::open(path.c_str(), O_WRONLY | O_CLOEXEC);
    REQUIRE(fd >= 0);
    const ssize_t n = ::pwrite(fd, &value, 1, static_cast<off_t>(offset));
    ::close(fd);
    REQUIRE(n == 1);
}

/// The N of the first "offset N" in a message, or -1.
long long reportedOffset(const std::string& message) {
    const std::size_t at = message.find("offset ");
    if (at == std::string::npos) return -1;
    const std::size_t digits = at + 7;
    const std::size_t end = message.find_first_not_of("0123456789", digits);
    if (end == digits) return -1;
    return std::stoll(message.substr(digits, end - digits));
}

/// Reads `ref`, which must fail as corrupted: checks the message names the segment file and an
/// offset inside the block (or right at its end for a short file).
void requireRejected(const SpillFile& spill, const SpillBlockRef& ref) {
    try {
        const auto block = spill.read(ref);
        FAIL("read returned a block of " << block.raw.size() << " bytes instead of throwing");
    } catch (const rf::RuntimeError& e) {
        const std::string message = e.what();
        INFO(message);
        CHECK(message.rfind(spill.segmentPath(ref.segment).string() + ": offset ", 0) == 0);
        CHECK_THAT(message, Catch::Contains("spill block corrupted"));
        const long long offset = reportedOffset(message);
        CHECK(offset >= static_cast<long long>(ref.offset));
        CHECK(offset <= static_cast<long long>(ref.offset + ref.blockBytes));
    }
}

struct Appended {
    SpillBlockRef ref;
    std::string kind;
    std::uint32_t stream;
    std::uint64_t seq;
    Bytes raw;
};

void requireReadsBack(const SpillFile& spill, const Appended& a) {
    const rf::SpillBlock block = spill.read(a.ref);
    REQUIRE(block.kind == a.kind);
    REQUIRE(block.stream == a.stream);
    REQUIRE(block.seq == a.seq);
    REQUIRE(block.raw == a.raw);
}

} // namespace

TEST_CASE("crc32c matches the Castagnoli check value and the iSCSI test vectors",
          "[engine][spill]") {
    CHECK(rf::crc32c("123456789", 9) == 0xE3069283u);
    CHECK(rf::crc32c(nullptr, 0) == 0u);
    std::array<unsigned char, 32> zeros{}, ones{}, ascending{};
    ones.fill(0xFF);
    for (std::size_t i = 0; i < ascending.size(); ++i) ascending[i] = static_cast<unsigned char>(i);
    CHECK(rf::crc32c(zeros.data(), zeros.size()) == 0x8A9136AAu);
    CHECK(rf::crc32c(ones.data(), ones.size()) == 0x62A8AB43u);
    CHECK(rf::crc32c(ascending.data(), ascending.size()) == 0x46DD794Eu);
}

TEST_CASE("crc32c equals a bitwise reference at every length and alignment, and chains",
          "[engine][spill]") {
    const auto bitwise = [](const unsigned char* p, std::size_t n) {
        std::uint32_t crc = 0xFFFFFFFFu;
        for (std::size_t i = 0; i < n; ++i) {
            crc ^= p[i];
            for (int bit = 0; bit < 8; ++bit) crc = (crc & 1) ? (crc >> 1) ^ 0x82F63B78u : crc >> 1;
        }
        return ~crc;
    };
    const Bytes data = randomBytes(200, 7);
    const auto* p = reinterpret_cast<const unsigned char*>(data.data());
    for (std::size_t start = 0; start < 8; ++start)
        for (std::size_t n = 0; start + n <= data.size(); ++n) {
            INFO("start " << start << " length " << n);
            REQUIRE(rf::crc32c(p + start, n) == bitwise(p + start, n));
        }
    for (std::size_t split = 0; split <= data.size(); ++split)
        REQUIRE(rf::crc32c(p + split, data.size() - split, rf::crc32c(p, split)) ==
                rf::crc32c(p, data.size()));
}

TEST_CASE("crc32c and crc32cPortable agree at every length and alignment", "[engine][spill]") {
    const Bytes data = randomBytes(300, 11);
    const auto* p = reinterpret_cast<const unsigned char*>(data.data());
    for (std::size_t start = 0; start < 8; ++start)
        for (std::size_t n = 0; start + n <= data.size(); ++n) {
            INFO("start " << start << " length " << n);
            REQUIRE(rf::crc32c(p + start, n, 0x12345678u) ==
                    rf::crc32cPortable(p + start, n, 0x12345678u));
        }
}

TEST_CASE("crc32cCombine gives the crc32c of a concatenation, empty parts included",
          "[engine][spill]") {
    const Bytes data = randomBytes(3000, 23);
    const auto* p = reinterpret_cast<const unsigned char*>(data.data());
    const std::uint32_t whole = rf::crc32c(p, data.size());
    for (std::size_t split = 0; split <= data.size(); split += split < 40 ? 1 : 37) {
        INFO("split at " << split);
        const std::uint32_t a = rf::crc32c(p, split);
        const std::uint32_t b = rf::crc32c(p + split, data.size() - split);
        REQUIRE(rf::crc32cCombine(a, b, data.size() - split) == whole);
    }
    // An empty second part leaves the first's CRC; an empty first part (CRC 0) gives the second's.
    CHECK(rf::crc32cCombine(whole, 0u, 0) == whole);
    CHECK(rf::crc32cCombine(0u, whole, data.size()) == whole);
    // Three parts, combined either way round.
    const std::uint32_t a = rf::crc32c(p, 1000), b = rf::crc32c(p + 1000, 1), c =
                                                     rf::crc32c(p + 1001, 1999);
    CHECK(rf::crc32cCombine(rf::crc32cCombine(a, b, 1), c, 1999) == whole);
    CHECK(rf::crc32cCombine(a, rf::crc32cCombine(b, c, 1999), 2000) == whole);
}

TEST_CASE("crc32cCombine holds at large lengths: 2^27 + 12,345 bytes summed directly, and the "
          "shift by lengths past 2^32 splits like the lengths",
          "[engine][spill]") {
    // Every bit of the length from 0 to 27 is used by some part: the zero-byte operators of
    // each power of two are checked against bytes actually summed.
    const std::size_t big = (std::size_t{1} << 27) + 12345;
    std::vector<unsigned char> data(big);
    std::mt19937_64 rng(5);
    for (auto& byte : data) byte = static_cast<unsigned char>(rng());
    const std::uint32_t whole = rf::crc32c(data.data(), data.size());
    for (const std::size_t head : {std::size_t{0}, std::size_t{1}, std::size_t{4097}, big / 2,
                                   big - 1, big}) {
        INFO("head " << head);
        CHECK(rf::crc32cCombine(rf::crc32c(data.data(), head),
                                rf::crc32c(data.data() + head, big - head), big - head) == whole);
    }
    // Beyond what a test can sum: the shift of a CRC through x + y bytes is its shift through x
    // bytes, then through y, for lengths with high bits set (combining with 0 only shifts).
    const std::uint32_t a = 0xDEADBEEFu, c = 0x01234567u;
    for (const std::uint64_t x : {std::uint64_t{1} << 32, (std::uint64_t{1} << 40) + 77,
                                  std::uint64_t{0xFFFFFFFFFF}})
        for (const std::uint64_t y : {std::uint64_t{3}, (std::uint64_t{1} << 33) + 5}) {
            INFO("x " << x << " y " << y);
            CHECK(rf::crc32cCombine(a, c, x + y) ==
                  rf::crc32cCombine(rf::crc32cCombine(a, 0u, x), c, y));
        }
}

TEST_CASE("spill blocks of every size round-trip across segments, read in any order",
          "[engine][spill]") {
    const int level = GENERATE(1, -3);
    rf::test::TempDir dir("spill");
    SpillFile spill(dir.path() / "q", "edge", 256 << 10, level);

    const std::string longKind(rf::kSpillMaxKindBytes, 'k');
    const std::vector<Bytes> payloads = {
        Bytes{},           Bytes{std::byte{0x5A}}, randomBytes(1 << 20, 1), Bytes(2 << 20),
        rampBytes(100000), randomBytes(300000, 2), randomBytes(3, 3),       rampBytes(65536),
    };
    std::vector<Appended> appended;
    for (int round = 0; round < 2; ++round)
        for (std::size_t i = 0; i < payloads.size(); ++i) {
            const std::string kind = i % 3 == 0 ? "" : i % 3 == 1 ? "image_tile" : longKind;
            const auto stream = static_cast<std::uint32_t>(round * 1000 + static_cast<int>(i));
            const std::uint64_t seq = (std::uint64_t{1} << 40) + appended.size();
            appended.push_back(
                {spill.append(kind, stream, seq, payloads[i]), kind, stream, seq, payloads[i]});
        }

    std::set<std::uint32_t> segments;
    for (const auto& a : appended) {
        segments.insert(a.ref.segment);
        CHECK(a.ref.rawBytes == a.raw.size());
    }
    REQUIRE(segments.size() >= 3);
    for (std::uint32_t s : segments) CHECK(fs::exists(spill.segmentPath(s)));

    for (const auto& a : appended) requireReadsBack(spill, a);
    for (auto it = appended.rbegin(); it != appended.rend(); ++it) requireReadsBack(spill, *it);
    std::vector<std::size_t> order(appended.size());
    for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
    std::shuffle(order.begin(), order.end(), std::mt19937(42));
    for (std::size_t i : order) requireReadsBack(spill, appended[i]);
}

TEST_CASE("spill segment files are named stem.NNNNNN.spill and appear only on first append",
          "[engine][spill]") {
    rf::test::TempDir dir("spill");
    SpillFile spill(dir / "work", "read.out", 1);
    CHECK(spill.segmentPath(3) == dir / "work" / "read.out.000003.spill");
    CHECK_FALSE(fs::exists(dir / "work"));
    spill.append("k", 0, 0, rampBytes(10));
    spill.append("k", 0, 1, rampBytes(10));
    CHECK(fileNames(dir / "work") ==
          std::vector<std::string>{"read.out.000000.spill", "read.out.000001.spill"});
}

TEST_CASE("spill block with one flipped byte is rejected, not trusted", "[engine][spill]") {
    const auto mask = static_cast<unsigned char>(GENERATE(0x01, 0x80, 0xFF));
    rf::test::TempDir dir("spill");
    SpillFile spill(dir.path(), "flip");
    const Appended filler{spill.append("image_tile", 1, 0, rampBytes(50)), "image_tile", 1, 0,
                          rampBytes(50)};
    const Appended target{spill.append("image_tile", 2, 9, rampBytes(300)), "image_tile", 2, 9,
                          rampBytes(300)};
    REQUIRE(target.ref.segment == filler.ref.segment);
    REQUIRE(target.ref.offset == filler.ref.blockBytes);
    const fs::path path = spill.segmentPath(target.ref.segment);
    const std::string original = rf::test::readFileBytes(path);
    REQUIRE(original.size() == target.ref.offset + target.ref.blockBytes);

    for (std::uint64_t i = target.ref.offset; i < original.size(); ++i) {
        INFO("flipped byte at offset " << i << " with mask " << int{mask});
        const auto byte = static_cast<unsigned char>(original[i]);
        patchByte(path, i, static_cast<unsigned char>(byte ^ mask));
        requireRejected(spill, target.ref);
        patchByte(path, i, byte);
    }
    requireReadsBack(spill, filler);
    requireReadsBack(spill, target);
}

TEST_CASE("spill block cut short at every length is rejected with its file and offset",
          "[engine][spill]") {
    rf::test::TempDir dir("spill");
    SpillFile spill(dir.path(), "cut");
    const Appended filler{spill.append("a", 0, 0, randomBytes(40, 5)), "a", 0, 0,
                          randomBytes(40, 5)};
    const Appended target{spill.append("b", 0, 1, rampBytes(500)), "b", 0, 1, rampBytes(500)};
    const fs::path path = spill.segmentPath(0);
    const std::string original = rf::test::readFileBytes(path);
    REQUIRE(original.size() == target.ref.offset + target.ref.blockBytes);

    for (std::size_t length = 0; length < original.size(); ++length) {
        INFO("file cut to " << length << " bytes");
        fs::resize_file(path, length);
        requireRejected(spill, target.ref);
        if (length < filler.ref.blockBytes) requireRejected(spill, filler.ref);
        rf::test::writeFileBytes(path, original);
    }
    requireReadsBack(spill, target);
}

TEST_CASE("released segments are deleted and the destructor removes every segment file",
          "[engine][spill]") {
    rf::test::TempDir dir("spill");
    {
        // 400 random bytes make blocks of about 460 bytes, so two fill a 900-byte segment.
        SpillFile spill(dir.path(), "fifo", 900);
        std::vector<Appended> blocks;
        for (std::uint64_t i = 0; i < 5; ++i)
            blocks.push_back(
                {spill.append("t", 0, i, randomBytes(400, i)), "t", 0, i, randomBytes(400, i)});
        REQUIRE(blocks[0].ref.segment == 0);
        REQUIRE(blocks[1].ref.segment == 0);
        REQUIRE(blocks[2].ref.segment == 1);
        REQUIRE(blocks[3].ref.segment == 1);
        REQUIRE(blocks[4].ref.segment == 2);

        spill.release(blocks[0].ref);
        CHECK(fs::exists(spill.segmentPath(0)));
        spill.release(blocks[1].ref);
        CHECK_FALSE(fs::exists(spill.segmentPath(0)));

        // The append segment is emptied, not deleted, and the next block goes to its start.
        spill.release(blocks[4].ref);
        REQUIRE(fs::exists(spill.segmentPath(2)));
        CHECK(fs::file_size(spill.segmentPath(2)) == 0);
        spill.release(blocks[2].ref);
        CHECK(fs::exists(spill.segmentPath(1)));
        const Appended next{spill.append("t", 0, 5, rampBytes(10)), "t", 0, 5, rampBytes(10)};
        CHECK(next.ref.segment == 2);
        CHECK(next.ref.offset == 0);
        requireReadsBack(spill, blocks[3]);
        requireReadsBack(spill, next);
        CHECK(fileNames(dir.path()) ==
              std::vector<std::string>{"fifo.000001.spill", "fifo.000002.spill"});
    }
    CHECK(fileNames(dir.path()).empty());
}

TEST_CASE("spill append segment drained before the next one starts is deleted when it does",
          "[engine][spill]") {
    rf::test::TempDir dir("spill");
    SpillFile spill(dir.path(), "s", 0); // every block starts a segment
    const SpillBlockRef a = spill.append("t", 0, 0, rampBytes(100));
    spill.release(a);
    CHECK(fileNames(dir.path()) == std::vector<std::string>{"s.000000.spill"});
    const SpillBlockRef b = spill.append("t", 0, 1, rampBytes(100));
    CHECK(b.segment == 1);
    CHECK(fileNames(dir.path()) == std::vector<std::string>{"s.000001.spill"});
}

TEST_CASE("spill counters add up what was written, read and is still on disk", "[engine][spill]") {
    rf::test::TempDir dir("spill");
    SpillFile spill(dir.path(), "count", 1024);
    const auto onDiskNow = [&] {
        std::uint64_t total = 0;
        for (const auto& entry : fs::directory_iterator(dir.path())) total += entry.file_size();
        return total;
    };
    CHECK(spill.bytesWritten() == 0);
    CHECK(spill.bytesOnDisk() == 0);

    std::vector<SpillBlockRef> refs;
    std::uint64_t blockTotal = 0, rawTotal = 0;
    for (std::uint64_t i = 0; i < 20; ++i) {
        const Bytes raw = i % 2 ? randomBytes(100 * i, i) : Bytes(1000 * i);
        refs.push_back(spill.append("c", 0, i, raw));
        blockTotal += refs.back().blockBytes;
        rawTotal += raw.size();
    }
    CHECK(spill.bytesWritten() == blockTotal);
    CHECK(spill.rawBytesWritten() == rawTotal);
    CHECK(spill.bytesOnDisk() == blockTotal);
    CHECK(spill.bytesOnDisk() == onDiskNow());
    CHECK(spill.bytesRead() == 0);
    REQUIRE(refs[9].segment < refs.back().segment);

    spill.read(refs[3]);
    spill.read(refs[3]);
    spill.read(refs[17]);
    CHECK(spill.bytesRead() == 2 * refs[3].blockBytes + refs[17].blockBytes);

    for (std::size_t i = 0; i < 10; ++i) spill.release(refs[i]);
    CHECK(spill.bytesOnDisk() == onDiskNow());
    CHECK(spill.bytesOnDisk() < blockTotal);
    CHECK(spill.bytesWritten() == blockTotal);
    for (std::size_t i = 10; i < refs.size(); ++i) spill.release(refs[i]);
    CHECK(spill.bytesOnDisk() == 0);
    CHECK(onDiskNow() == 0);
}

TEST_CASE("spill appends from two threads, interleaved with reads and releases, all read back "
          "intact",
          "[engine][spill]") {
    rf::test::TempDir dir("spill");
    SpillFile spill(dir.path(), "mt", 64 << 10);
    constexpr int kPerThread = 300;
    const auto payloadFor = [](int thread, int i) {
        return randomBytes(static_cast<std::size_t>((i * 37) % 5000),
                           static_cast<std::uint64_t>(thread * 100000 + i));
    };
    std::vector<std::vector<SpillBlockRef>> refs(2);
    std::vector<std::string> failures(2);
    const auto appender = [&](int thread) {
        try {
            for (int i = 0; i < kPerThread; ++i) {
                const auto seq = static_cast<std::uint64_t>(i);
                refs[thread].push_back(spill.append("mt", static_cast<std::uint32_t>(thread), seq,
                                                    payloadFor(thread, i)));
                const rf::SpillBlock back = spill.read(refs[thread].back());
                if (back.raw != payloadFor(thread, i) || back.seq != seq)
                    failures[thread] += "block " + std::to_string(i) + " differs; ";
            }
        } catch (const std::exception& e) {
            failures[thread] += e.what();
        }
    };
    std::thread first(appender, 0), second(appender, 1);
    first.join();
    second.join();
    CHECK(failures[0].empty());
    CHECK(failures[1].empty());

    for (int thread = 0; thread < 2; ++thread)
        for (int i = 0; i < kPerThread; ++i) {
            const rf::SpillBlock block = spill.read(refs[thread][i]);
            REQUIRE(block.stream == static_cast<std::uint32_t>(thread));
            REQUIRE(block.seq == static_cast<std::uint64_t>(i));
            REQUIRE(block.raw == payloadFor(thread, i));
        }

    const auto releaser = [&](int thread) {
        try {
            for (int i = 0; i < kPerThread; ++i) {
                if (spill.read(refs[thread][i]).raw != payloadFor(thread, i))
                    failures[thread] += "block " + std::to_string(i) + " differs; ";
                spill.release(refs[thread][i]);
            }
        } catch (const std::exception& e) {
            failures[thread] += e.what();
        }
    };
    std::thread third(releaser, 0), fourth(releaser, 1);
    third.join();
    fourth.join();
    CHECK(failures[0].empty());
    CHECK(failures[1].empty());
    CHECK(spill.bytesOnDisk() == 0);
}

TEST_CASE("spill append on a full disk names the file and leaves no partial block, and smaller "
          "appends still work (when tmpfs can be mounted)",
          "[engine][spill]") {
    rf::test::TempDir dir("spill");
    TmpfsMount mount(dir.path(), "1m");
    if (!mount.isMounted()) {
        WARN("not run: cannot mount a tmpfs on " << dir.path() << ": " << mount.error());
        return;
    }
    {
        SpillFile spill(dir.path(), "full");
        const Appended first{spill.append("t", 0, 0, randomBytes(600 << 10, 1)), "t", 0, 0,
                             randomBytes(600 << 10, 1)};
        const fs::path path = spill.segmentPath(0);
        try {
            spill.append("t", 0, 1, randomBytes(600 << 10, 2));
            FAIL("append of 600 KiB to a 1 MiB tmpfs already holding 600 KiB did not throw");
        } catch (const rf::RuntimeError& e) {
            const std::string message = e.what();
            INFO(message);
            CHECK(message.rfind("spill file " + path.string() + ": cannot write ", 0) == 0);
            CHECK_THAT(message,
                       Catch::Contains("at offset " + std::to_string(first.ref.blockBytes)));
            CHECK_THAT(message, Catch::Contains("No space left on device"));
            CHECK_THAT(message, Catch::Contains("--work"));
        }
        CHECK(fs::file_size(path) == first.ref.blockBytes);
        CHECK(spill.bytesOnDisk() == first.ref.blockBytes);
        CHECK(spill.bytesWritten() == first.ref.blockBytes);

        // Fits only because the failed block was truncated away.
        const Appended second{spill.append("t", 0, 2, randomBytes(200 << 10, 3)), "t", 0, 2,
                              randomBytes(200 << 10, 3)};
        CHECK(second.ref.offset == first.ref.blockBytes);
        requireReadsBack(spill, first);
        requireReadsBack(spill, second);
    }
    CHECK(fileNames(dir.path()).empty());
}

TEST_CASE("spill rejects a kind longer than 64 bytes and an out-of-range zstd level",
          "[engine][spill]") {
    rf::test::TempDir dir("spill");
    CHECK_THROWS_AS(SpillFile(dir.path(), "x", 1024, 1000), std::invalid_argument);
    SpillFile spill(dir.path(), "x");
    CHECK_THROWS_AS(spill.append(std::string(rf::kSpillMaxKindBytes + 1, 'k'), 0, 0, {}),
                    std::invalid_argument);
    CHECK(fileNames(dir.path()).empty());
}

TEST_CASE("spill refuses to read or release a block twice released or never appended",
          "[engine][spill]") {
    rf::test::TempDir dir("spill");
    SpillFile spill(dir.path(), "x", 1);
    const SpillBlockRef a = spill.append("t", 0, 0, rampBytes(10));
    spill.append("t", 0, 1, rampBytes(10));
    spill.release(a);
    CHECK_THROWS_AS(spill.read(a), std::logic_error);
    CHECK_THROWS_AS(spill.release(a), std::logic_error);
    SpillBlockRef unknown;
    unknown.segment = 7;
    CHECK_THROWS_AS(spill.read(unknown), std::logic_error);
}

TEST_CASE("decodeSpillBlock decodes a block's bytes as read() does, and names its place on error",
          "[engine][spill]") {
    rf::test::TempDir dir("spill");
    SpillFile spill(dir.path(), "q");
    const Bytes raw = rampBytes(5000);
    const SpillBlockRef ref = spill.append("image_tile", 3, 9, raw);
    std::string onDisk(static_cast<std::size_t>(ref.blockBytes), '\0');
    {
        std::ifstream in(spill.segmentPath(ref.segment), std::ios::binary);
        in.seekg(static_cast<std::streamoff>(ref.offset));
        in.read(onDisk.data(), static_cast<std::streamsize>(onDisk.size()));
        REQUIRE(in.gcount() == static_cast<std::streamsize>(onDisk.size()));
    }
    const auto* bytes = reinterpret_cast<const unsigned char*>(onDisk.data());
    const rf::SpillBlock block =
        rf::decodeSpillBlock(bytes, onDisk.size(), ref.rawBytes, "mem.spill", 100);
    CHECK(block.kind == "image_tile");
    CHECK(block.stream == 3);
    CHECK(block.seq == 9);
    CHECK(block.raw == raw);
    // A ref's raw size is trusted, the block's own is checked against it before any allocation.
    CHECK_THROWS_WITH(rf::decodeSpillBlock(bytes, onDisk.size(), ref.rawBytes + 1, "mem.spill", 100),
                      Catch::StartsWith("mem.spill: offset 134: ") &&
                          Catch::Contains("raw size 5000, expected 5001"));
    CHECK_THROWS_WITH(rf::decodeSpillBlock(bytes, 10, ref.rawBytes, "mem.spill", 100),
                      Catch::StartsWith("mem.spill: offset 100: ") &&
                          Catch::Contains("shorter than the smallest block"));
}

namespace {

void put(std::string& out, std::uint64_t v, int bytes) {
    for (int i = 0; i < bytes; ++i) out += static_cast<char>((v >> (8 * i)) & 0xFF);
}

/// A spill block whose zstd frame declares `rawBytes` of zeros as 128 KiB RLE blocks (about 4
/// bytes each), its CRC right: what a crafted or corrupt segment could hold.
std::string rleBlock(std::uint64_t rawBytes) {
    std::string frame;
    put(frame, 0xFD2FB528u, 4);
    frame += '\xE0';  // 8-byte content size, single segment
    put(frame, rawBytes, 8);
    const std::uint64_t blocks = rawBytes / (128u << 10);
    for (std::uint64_t b = 0; b < blocks; ++b) {
        put(frame, (128u << 10) << 3 | 1u << 1 | (b + 1 == blocks ? 1u : 0u), 3);
        frame += '\0';  // the byte the block repeats
    }
    std::string block = "RFSB";
    put(block, 1, 4);
    put(block, 10, 4);
    block += "image_tile";
    put(block, 0, 4);
    put(block, 0, 8);
    put(block, rawBytes, 8);
    put(block, frame.size(), 8);
    block += frame;
    put(block, rf::crc32c(block.data(), block.size()), 4);
    return block;
}

} // namespace

TEST_CASE("decodeSpillBlock refuses a block declaring more than the largest chunk the engine "
          "stores before allocating it, even when its caller expects that size",
          "[engine][spill]") {
    const std::string block = rleBlock(2ull << 30);
    REQUIRE(block.size() < 70000);
    const auto* bytes = reinterpret_cast<const unsigned char*>(block.data());
    CHECK_THROWS_WITH(rf::decodeSpillBlock(bytes, block.size(), 2ull << 30, "mem.spill", 0),
                      Catch::StartsWith("mem.spill: offset 34: ") &&
                          Catch::Contains("raw size 2147483648 is more than the largest chunk "
                                          "the engine writes (1.00 GiB)"));
    // Within the bound, the same kind of frame decodes (zeros): the check is the bound alone.
    const std::string small = rleBlock(1u << 20);
    const rf::SpillBlock decoded = rf::decodeSpillBlock(
        reinterpret_cast<const unsigned char*>(small.data()), small.size(), 1u << 20, "mem.spill", 0);
    CHECK(decoded.raw.size() == (1u << 20));
}
