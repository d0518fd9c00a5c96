/// @file
/// @brief Corrupt spill bytes at seeded random positions: every block reads back exactly or throws
/// SpillCorruption naming its file and offset, never anything else; the FIFOs built on SpillFile
/// pass the SpillCorruption on.
#include "engine/edge_buffer.h"
#include "engine/errors.h"
#include "engine/spill.h"
#include "tests/support/fake_source.h"
#include "tests/support/temp_dir.h"

#include <catch2/catch.hpp>

#include <random>
#include <string>

#include <fcntl.h>
#include <unistd.h>

namespace {

using rf::SpillBlockRef;
using rf::SpillCorruption;
using rf::SpillFile;
using Bytes = std::vector<std::byte>;
namespace fs = std::filesystem;

struct Appended {
    std::string kind;
    std::uint32_t stream = 0;
    std::uint64_t seq = 0;
    Bytes raw;
    SpillBlockRef ref;
};

/// Half random bytes, half runs, so the zstd frames hold both literals and matches.
Bytes mixedBytes(std::size_t size, std::mt19937_64& rng) {
    Bytes out(size);
    for (std::size_t i = 0; i < size; ++i)
        out[i] = static_cast<std::byte>(i < size / 2 ? rng() & 0xFF : (i / 37) & 0xFF);
    return out;
}

/// Writes through the path, not a new file: the SpillFile keeps its descriptor on this inode.
void overwrite(const fs::path& path, const std::string& bytes) {
    const int fd = ::open(path.c_str(), O_WRONLY | O_CLOEXEC);
    REQUIRE(fd >= 0);
    const ssize_t n = ::pwrite(fd, bytes.data(), bytes.size(), 0);
    const int truncated = ::ftruncate(fd, static_cast<off_t>(bytes.size()));
    ::close(fd);
    REQUIRE(n == static_cast<ssize_t>(bytes.size()));
    REQUIRE(truncated == 0);
}

void truncateTo(const fs::path& path, std::uint64_t size) {
    REQUIRE(::truncate(path.c_str(), static_cast<off_t>(size)) == 0);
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
    return std::stoll(message.substr(at + 7));
}

/// Reads one block. @return true if it came back exactly as appended, false if it threw a
/// SpillCorruption naming the segment and an offset inside the block; fails the test otherwise.
bool readsBackExactly(const SpillFile& file, const Appended& block, const fs::path& segment) {
    try {
        const rf::SpillBlock back = file.read(block.ref);
        CHECK(back.kind == block.kind);
        CHECK(back.stream == block.stream);
        CHECK(back.seq == block.seq);
        CHECK(back.raw == block.raw);
        return true;
    } catch (const SpillCorruption& e) {
        const std::string message = e.what();
        INFO(message);
        CHECK_THAT(message, Catch::StartsWith(segment.string() + ": offset "));
        const long long offset = reportedOffset(message);
        CHECK(offset >= static_cast<long long>(block.ref.offset));
        CHECK(offset <= static_cast<long long>(block.ref.offset + block.ref.blockBytes));
        return false;
    } catch (const std::exception& e) {
        FAIL("not a SpillCorruption: " << e.what());
    } catch (...) {
        FAIL("a non-standard exception");
    }
    return false;
}

bool overlaps(const SpillBlockRef& ref, std::uint64_t from, std::uint64_t to) {
    return ref.offset < to && from < ref.offset + ref.blockBytes;
}

} // namespace

TEST_CASE("a spill segment with any one byte flipped or cut anywhere reads back exactly outside "
          "the damage and throws SpillCorruption with the file and offset inside it",
          "[engine][spill][fuzz]") {
    rf::test::TempDir dir("rfspillfuzz");
    std::mt19937_64 rng(20261215);
    SpillFile file(dir.path(), "fuzz");
    std::vector<Appended> blocks;
    for (int i = 0; i < 6; ++i) {
        Appended a;
        a.kind = std::string(std::uniform_int_distribution<std::size_t>(0, 64)(rng), 'k');
        a.stream = static_cast<std::uint32_t>(rng());
        a.seq = rng();
        a.raw = mixedBytes(std::uniform_int_distribution<std::size_t>(0, 20000)(rng), rng);
        a.ref = file.append(a.kind, a.stream, a.seq, a.raw);
        blocks.push_back(std::move(a));
    }
    const fs::path segment = file.segmentPath(0);
    const std::string pristine = rf::test::readFileBytes(segment);
    REQUIRE(pristine.size() == blocks.back().ref.offset + blocks.back().ref.blockBytes);

    SECTION("300 single-byte flips") {
        for (int trial = 0; trial < 300; ++trial) {
            const std::uint64_t at =
                std::uniform_int_distribution<std::uint64_t>(0, pristine.size() - 1)(rng);
            const auto mask =
                static_cast<unsigned char>(std::uniform_int_distribution<int>(1, 255)(rng));
            INFO("trial " << trial << ": byte " << at << " xor " << int{mask});
            overwrite(segment, pristine);
            patchByte(segment, at, static_cast<unsigned char>(pristine[at]) ^ mask);
            for (const Appended& block : blocks)
                CHECK(readsBackExactly(file, block, segment) != overlaps(block.ref, at, at + 1));
        }
    }
    SECTION("50 truncations") {
        for (int trial = 0; trial < 50; ++trial) {
            const std::uint64_t size =
                std::uniform_int_distribution<std::uint64_t>(0, pristine.size() - 1)(rng);
            INFO("trial " << trial << ": cut to " << size << " bytes");
            overwrite(segment, pristine);
            truncateTo(segment, size);
            for (const Appended& block : blocks)
                CHECK(readsBackExactly(file, block, segment) !=
                      overlaps(block.ref, size, pristine.size()));
        }
    }
    overwrite(segment, pristine);
    for (const Appended& block : blocks) CHECK(readsBackExactly(file, block, segment));
}

TEST_CASE("an edge queue and a hold buffer pass a corrupt spill block on as SpillCorruption",
          "[engine][spill][fuzz]") {
    rf::test::TempDir dir("rfspillfuzz");
    rf::PayloadCodecs codecs;
    codecs.add(rf::test::kTestBlockKind,
               [](auto bytes) { return rf::test::TestBlock::decode(bytes); });
    const auto payload = [](std::uint64_t index) {
        auto b = std::make_shared<rf::test::TestBlock>();
        b->index = index;
        b->data.resize(3000);
        for (std::size_t k = 0; k < b->data.size(); ++k)
            b->data[k] = rf::test::patternByte(0, index, k);
        return b;
    };
    rf::SpillCounters counters;

    SECTION("EdgeBuffer::readBlock") {
        rf::EdgeBuffer queue(dir.path(), "queue", counters);
        const SpillBlockRef ref = queue.writeBlock(*payload(0), 0, 0);
        const fs::path segment = dir / "queue.000000.spill";
        const std::string bytes = rf::test::readFileBytes(segment);
        const std::uint64_t at = ref.offset + ref.blockBytes / 2;
        patchByte(segment, at, static_cast<unsigned char>(~static_cast<unsigned char>(bytes[at])));
        CHECK_THROWS_MATCHES(queue.readBlock(ref, codecs), SpillCorruption,
                             Catch::Matchers::Predicate<SpillCorruption>(
                                 [&](const SpillCorruption& e) {
                                     return std::string(e.what()).find(segment.string()) == 0;
                                 },
                                 "names the segment file first"));
    }
    SECTION("SpillingHoldBuffer::pop") {
        // 100 bytes hold nothing of 3 kB payloads: every push goes to disk.
        rf::MemoryBudget budget(100, 1);
        rf::SpillingHoldBuffer hold(budget, 0, codecs, dir.path(), "hold", counters);
        const fs::path segment = dir / "hold.000000.spill";
        hold.push(payload(0));
        const std::uint64_t secondAt = fs::file_size(segment);
        hold.push(payload(1));
        const std::uint64_t secondEnd = fs::file_size(segment);
        REQUIRE(counters.spilledChunks == 2);
        const std::uint64_t at = (secondAt + secondEnd) / 2;
        const std::string bytes = rf::test::readFileBytes(segment);
        patchByte(segment, at, static_cast<unsigned char>(~static_cast<unsigned char>(bytes[at])));

        const rf::PayloadPtr first = hold.pop();
        REQUIRE(first);
        CHECK(static_cast<const rf::test::TestBlock&>(*first).data ==
              static_cast<const rf::test::TestBlock&>(*payload(0)).data);
        CHECK_THROWS_AS(hold.pop(), SpillCorruption);
    }
}
