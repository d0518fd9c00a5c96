/// @file
/// @brief Checkpoints: round trips of several streams, atomic publication, end-record checks,
/// hand-made bad records, disk full, and a flip-and-truncate fuzz sweep.
#include "engine/stream_checkpoint.h"

#include "engine/errors.h"
#include "engine/shard_bucket.h"
#include "engine/spill.h"
#include "tests/support/temp_dir.h"
#include "tests/support/tmpfs_mount.h"

#include <catch2/catch.hpp>

#include <algorithm>
#include <random>

namespace {

using rf::CheckpointItem;
using rf::CheckpointReader;
using rf::CheckpointWriter;
namespace fs = std::filesystem;

constexpr rf::ChunkKind kNoteKind = "checkpoint_test_note";
constexpr rf::ChunkKind kScanHeaderKind = "checkpoint_test_header";

/// A label and some bytes; the same shape serves as chunk payload and as stream header.
struct Note final : rf::Payload {
    Note(rf::ChunkKind noteKind, std::string noteLabel, std::vector<std::uint8_t> noteData)
        : payloadKind(noteKind), label(std::move(noteLabel)), data(std::move(noteData)) {}

    rf::ChunkKind kind() const override { return payloadKind; }
    std::size_t bytes() const override { return sizeof(Note) + label.size() + data.size(); }
    std::uint64_t points() const override { return data.size(); }
    void serialize(std::vector<std::byte>& out) const override {
        rf::ByteWriter w(out);
        w.str(label);
        w.u64(data.size());
        w.raw(data.data(), data.size());
    }

    rf::ChunkKind payloadKind;
    std::string label;
    std::vector<std::uint8_t> data;
};

rf::PayloadDecoder noteDecoder(rf::ChunkKind kind) {
    return [kind](std::span<const std::byte> bytes) -> rf::PayloadPtr {
        rf::ByteReader r(bytes);
        std::string label = r.str();
        const std::uint64_t size = r.u64();
        if (size != r.remaining())
            throw rf::RuntimeError("note of " + std::to_string(size) + " bytes in " +
                                   std::to_string(r.remaining()));
        std::vector<std::uint8_t> data(static_cast<std::size_t>(size));
        r.raw(data.data(), data.size());
        return std::make_shared<Note>(kind, std::move(label), std::move(data));
    };
}

const rf::PayloadCodecs& codecs() {
    static const rf::PayloadCodecs instance = [] {
        rf::PayloadCodecs c;
        c.add(kNoteKind, noteDecoder(kNoteKind));
        c.add(kScanHeaderKind, noteDecoder(kScanHeaderKind));
        return c;
    }();
    return instance;
}

std::shared_ptr<const Note> note(const std::string& label, std::size_t size, std::uint64_t seed) {
    std::mt19937_64 rng(seed);
    std::vector<std::uint8_t> data(size);
    // Half repetitive, half random, so zstd has something to compress and something it cannot.
    for (std::size_t i = 0; i < size; ++i)
        data[i] = static_cast<std::uint8_t>(i % 2 ? rng() & 0xFF : i % 7);
    return std::make_shared<const Note>(kNoteKind, label, std::move(data));
}

rf::StreamInfo streamInfo(const std::string& headerLabel, std::uint64_t chunks,
                          std::uint64_t points) {
    rf::StreamInfo info;
    info.id = 42;
    info.name = "ignored/" + headerLabel;
    if (!headerLabel.empty())
        info.header = std::make_shared<const Note>(kScanHeaderKind, headerLabel,
                                                   std::vector<std::uint8_t>{1, 2, 3});
    info.expectedChunks = chunks;
    info.expectedPoints = points;
    info.sourceIdentity = "not kept";
    return info;
}

std::string hexBytes(const rf::Payload* payload) {
    if (!payload) return "none";
    std::vector<std::byte> bytes;
    payload->serialize(bytes);
    std::string out = std::string(payload->kind()) + ":";
    static constexpr char kDigits[] = "0123456789abcdef";
    for (const std::byte b : bytes) {
        out += kDigits[std::to_integer<unsigned>(b) >> 4];
        out += kDigits[std::to_integer<unsigned>(b) & 15];
    }
    return out;
}

/// Everything an item says, as one comparable line.
std::string describe(const CheckpointItem& item) {
    if (item.type == CheckpointItem::Type::Stream)
        return "S " + std::to_string(item.streamIndex) + " '" + item.relativeName + "' name '" +
               item.info.name + "' id " + std::to_string(item.info.id) + " chunks " +
               std::to_string(item.info.expectedChunks) + " points " +
               std::to_string(item.info.expectedPoints) + " identity '" +
               item.info.sourceIdentity + "' header " + hexBytes(item.info.header.get());
    return "C " + std::to_string(item.streamIndex) + " " + hexBytes(item.payload.get());
}

std::vector<std::string> readAll(const fs::path& path,
                                 std::uint64_t maxChunkBytes = rf::kMaxStoredChunkBytes) {
    CheckpointReader reader(path, codecs(), maxChunkBytes);
    std::vector<std::string> items;
    while (auto item = reader.next()) items.push_back(describe(*item));
    CHECK(reader.bytesRead() == fs::file_size(path));
    CHECK_FALSE(reader.next().has_value());
    return items;
}

/// Writes the checkpoint the tests share: the unit's own stream (with a header) and two
/// sub-streams (one without a header), chunks interleaved across them, one of them empty.
std::uint64_t writeSample(const fs::path& path) {
    CheckpointWriter writer(path);
    const std::uint32_t own = writer.declareStream("", streamInfo("scan_a", 3, 300));
    writer.append(own, *note("own 0", 100, 1));
    const std::uint32_t voxelA = writer.declareStream("voxel_0_0_0", streamInfo("vox", 2, 0));
    writer.append(voxelA, *note("a 0", 5000, 2));
    writer.append(own, *note("own 1", 100, 3));
    const std::uint32_t voxelB = writer.declareStream("voxel_1_0_0", streamInfo("", 0, 0));
    writer.append(voxelB, *note("", 0, 4));
    writer.append(voxelA, *note("a 1", 1, 5));
    writer.append(own, *note("own 2", 100, 6));
    writer.declareStream("voxel_2_0_0", streamInfo("", 0, 0));
    CHECK(writer.chunkCount() == 6);
    return writer.commit();
}

std::vector<std::string> expectedSample() {
    auto stream = [](std::uint32_t index, const std::string& name, const std::string& header,
                     std::uint64_t chunks, std::uint64_t points) {
        CheckpointItem item;
        item.type = CheckpointItem::Type::Stream;
        item.streamIndex = index;
        item.relativeName = name;
        item.info.name = name;
        item.info.expectedChunks = chunks;
        item.info.expectedPoints = points;
        item.info.header = streamInfo(header, 0, 0).header;
        return describe(item);
    };
    auto chunk = [](std::uint32_t index, rf::PayloadPtr payload) {
        CheckpointItem item;
        item.type = CheckpointItem::Type::Chunk;
        item.streamIndex = index;
        item.payload = std::move(payload);
        return describe(item);
    };
    return {stream(0, "", "scan_a", 3, 300),       chunk(0, note("own 0", 100, 1)),
            stream(1, "voxel_0_0_0", "vox", 2, 0), chunk(1, note("a 0", 5000, 2)),
            chunk(0, note("own 1", 100, 3)),       stream(2, "voxel_1_0_0", "", 0, 0),
            chunk(2, note("", 0, 4)),              chunk(1, note("a 1", 1, 5)),
            chunk(0, note("own 2", 100, 6)),       stream(3, "voxel_2_0_0", "", 0, 0)};
}

std::vector<std::string> fileNames(const fs::path& dir) {
    std::vector<std::string> names;
    for (const auto& entry : fs::directory_iterator(dir)) names.push_back(entry.path().filename());
    std::sort(names.begin(), names.end());
    return names;
}

/// Reads the whole file, which must fail with "PATH: offset N: ..." whose message contains
/// `expected`; @return the message.
std::string requireRejected(const fs::path& path, const std::string& expected,
                            std::uint64_t maxChunkBytes = rf::kMaxStoredChunkBytes) {
    try {
        const auto items = readAll(path, maxChunkBytes);
        FAIL("read " << items.size() << " items instead of throwing");
    } catch (const rf::RuntimeError& e) {
        const std::string message = e.what();
        INFO(message);
        CHECK(message.rfind(path.string() + ": offset ", 0) == 0);
        CHECK_THAT(message, Catch::Contains(expected));
        return message;
    }
    return {};
}

// Hand-made files, for records the writer never produces.

void putU32(std::string& out, std::uint32_t v) {
    for (int i = 0; i < 4; ++i) out += static_cast<char>((v >> (8 * i)) & 0xFF);
}

void putU64(std::string& out, std::uint64_t v) {
    for (int i = 0; i < 8; ++i) out += static_cast<char>((v >> (8 * i)) & 0xFF);
}

void putStr(std::string& out, const std::string& s) {
    putU32(out, static_cast<std::uint32_t>(s.size()));
    out += s;
}

std::string record(char type, const std::string& body) {
    std::string out(1, type);
    putU32(out, static_cast<std::uint32_t>(body.size()));
    out += body;
    putU32(out, rf::crc32c(out.data(), out.size()));
    return out;
}

/// A zstd frame that declares `mib` MiB of content and holds it as 128 KiB RLE blocks of zeros:
/// about 4 bytes per block, so a 16 KiB file can ask for 512 MiB (zstd's bound is 32768x).
std::string rleZstdFrame(std::uint64_t mib) {
    std::string out;
    putU32(out, 0xFD2FB528u);
    out += '\xE0';  // 8-byte content size, single segment, no checksum, no dictionary
    putU64(out, mib << 20);
    const std::uint64_t blocks = (mib << 20) / (128u << 10);
    for (std::uint64_t b = 0; b < blocks; ++b) {
        const std::uint32_t header = (128u << 10) << 3 | 1u << 1 | (b + 1 == blocks ? 1u : 0u);
        for (int i = 0; i < 3; ++i) out += static_cast<char>((header >> (8 * i)) & 0xFF);
        out += '\0';
    }
    return out;
}

std::string fileHeader() { return std::string("RFCK") + std::string("\x02\0\0\0", 4); }

std::string streamBody(std::uint32_t index, const std::string& name, std::uint32_t port = 0) {
    std::string body;
    putU32(body, index);
    putStr(body, name);
    putU32(body, port);
    putU64(body, 0);
    putU64(body, 0);
    putStr(body, "");
    putU64(body, 0);
    return body;
}

std::string endRecord(std::uint64_t streams, std::uint64_t chunks) {
    std::string body;
    putU64(body, streams);
    putU64(body, chunks);
    return record('E', body);
}

} // namespace

TEST_CASE("checkpoint of several streams with interleaved chunks reads back the same streams, "
          "headers, counts and payloads in order",
          "[engine][checkpoint]") {
    rf::test::TempDir dir("checkpoint");
    const fs::path path = dir / "unit.ckpt";
    const std::uint64_t size = writeSample(path);
    CHECK(size == fs::file_size(path));
    CHECK(readAll(path) == expectedSample());
}

TEST_CASE("checkpoint keeps each stream's output port, and one name may be used once per port",
          "[engine][checkpoint]") {
    rf::test::TempDir dir("checkpoint");
    const fs::path path = dir / "ports.ckpt";
    {
        CheckpointWriter writer(path);
        const std::uint32_t own = writer.declareStream("", streamInfo("", 0, 0));
        const std::uint32_t first = writer.declareStream("part", streamInfo("", 0, 0));
        const std::uint32_t second = writer.declareStream("part", streamInfo("", 0, 0), 1);
        CHECK(second != first);
        CHECK_THROWS_AS(writer.declareStream("part", streamInfo("", 0, 0), 1), std::logic_error);
        writer.append(second, *note("on port 1", 8, 1));
        writer.append(first, *note("on port 0", 8, 2));
        writer.append(own, *note("own", 8, 3));
        writer.commit();
    }
    CheckpointReader reader(path, codecs());
    std::vector<std::pair<std::string, std::uint32_t>> declared;
    std::vector<std::pair<std::uint32_t, std::string>> chunks;
    while (auto item = reader.next()) {
        if (item->type == CheckpointItem::Type::Stream)
            declared.emplace_back(item->relativeName, item->port);
        else
            chunks.emplace_back(item->streamIndex, dynamic_cast<const Note&>(*item->payload).label);
    }
    CHECK(declared == std::vector<std::pair<std::string, std::uint32_t>>{{"", 0}, {"part", 0},
                                                                         {"part", 1}});
    CHECK(chunks == std::vector<std::pair<std::uint32_t, std::string>>{
                        {2, "on port 1"}, {1, "on port 0"}, {0, "own"}});
}

TEST_CASE("checkpoint bytes are identical across writes of the same streams",
          "[engine][checkpoint]") {
    rf::test::TempDir dir("checkpoint");
    writeSample(dir / "a.ckpt");
    writeSample(dir / "b.ckpt");
    CHECK(rf::test::readFileBytes(dir / "a.ckpt") == rf::test::readFileBytes(dir / "b.ckpt"));
}

TEST_CASE("checkpoint with payloads far beyond the write buffer round trips",
          "[engine][checkpoint]") {
    rf::test::TempDir dir("checkpoint");
    const fs::path path = dir / "big.ckpt";
    std::vector<std::string> expected;
    {
        CheckpointWriter writer(path);
        const std::uint32_t own = writer.declareStream("", streamInfo("", 0, 0));
        for (int i = 0; i < 4; ++i) writer.append(own, *note("big", 3u << 20, 10u + unsigned(i)));
        for (int i = 0; i < 300; ++i) writer.append(own, *note("small", 64, 20u + unsigned(i)));
        writer.commit();
    }
    CheckpointReader reader(path, codecs());
    std::uint64_t chunks = 0;
    while (auto item = reader.next()) {
        if (item->type != CheckpointItem::Type::Chunk) continue;
        const auto& got = dynamic_cast<const Note&>(*item->payload);
        const auto want = chunks < 4 ? note("big", 3u << 20, 10 + chunks)
                                     : note("small", 64, 20 + chunks - 4);
        REQUIRE(got.label == want->label);
        REQUIRE(got.data == want->data);
        ++chunks;
    }
    CHECK(chunks == 304);
}

TEST_CASE("checkpoint appears under its final name only at commit and leaves no temporary "
          "when abandoned",
          "[engine][checkpoint]") {
    rf::test::TempDir dir("checkpoint");
    const fs::path path = dir / "sub" / "unit.ckpt";
    {
        CheckpointWriter writer(path);
        CHECK(writer.finalPath() == path);
        const std::uint32_t own = writer.declareStream("", streamInfo("h", 1, 1));
        writer.append(own, *note("x", 3u << 20, 1));
        CHECK_FALSE(fs::exists(path));
        CHECK(fileNames(dir / "sub").size() == 1);
    }
    CHECK(fileNames(dir / "sub").empty());

    {
        CheckpointWriter writer(path);
        writer.declareStream("", streamInfo("", 0, 0));
        CHECK_FALSE(fs::exists(path));
        writer.commit();
        CHECK(fileNames(dir / "sub") == std::vector<std::string>{"unit.ckpt"});
    }
    CHECK(fileNames(dir / "sub") == std::vector<std::string>{"unit.ckpt"});
}

TEST_CASE("checkpoint writer refuses a name declared twice, an undeclared stream and use after "
          "commit",
          "[engine][checkpoint]") {
    rf::test::TempDir dir("checkpoint");
    CheckpointWriter writer(dir / "unit.ckpt");
    writer.declareStream("", streamInfo("", 0, 0));
    const std::uint32_t sub = writer.declareStream("voxel_1", streamInfo("", 0, 0));
    CHECK(sub == 1);
    CHECK_THROWS_AS(writer.declareStream("voxel_1", streamInfo("", 0, 0)), std::logic_error);
    CHECK_THROWS_AS(writer.declareStream("", streamInfo("", 0, 0)), std::logic_error);
    CHECK_THROWS_AS(writer.append(2, *note("x", 1, 1)), std::logic_error);
    writer.commit();
    CHECK_THROWS_AS(writer.append(0, *note("x", 1, 1)), std::logic_error);
    CHECK_THROWS_AS(writer.commit(), std::logic_error);
    // The refused calls left nothing behind: the file holds exactly the two streams.
    CHECK(readAll(dir / "unit.ckpt").size() == 2);
    CHECK_THROWS_AS(CheckpointWriter(dir / "x.ckpt", 1000), std::invalid_argument);
}

TEST_CASE("checkpoint without its end record is rejected at the offset where it ends",
          "[engine][checkpoint]") {
    rf::test::TempDir dir("checkpoint");
    const fs::path path = dir / "unit.ckpt";
    writeSample(path);
    std::string bytes = rf::test::readFileBytes(path);
    bytes.resize(bytes.size() - 33);  // the end record: 5 prefix + 24 body + 4 CRC
    rf::test::writeFileBytes(path, bytes);
    const std::string message = requireRejected(path, "without the end record");
    CHECK_THAT(message, Catch::StartsWith(path.string() + ": offset " +
                                          std::to_string(bytes.size()) + ":"));
}

TEST_CASE("checkpoint with bytes after its end record is rejected", "[engine][checkpoint]") {
    rf::test::TempDir dir("checkpoint");
    const fs::path path = dir / "unit.ckpt";
    const std::uint64_t size = writeSample(path);
    rf::test::writeFileBytes(path, rf::test::readFileBytes(path) + "xyz");
    const std::string message = requireRejected(path, "3 bytes after the end record");
    CHECK_THAT(message, Catch::StartsWith(path.string() + ": offset " + std::to_string(size)));
}

TEST_CASE("checkpoint reader rejects a missing file, another file type and another version",
          "[engine][checkpoint]") {
    rf::test::TempDir dir("checkpoint");
    const fs::path path = dir / "unit.ckpt";
    CHECK_THROWS_WITH(CheckpointReader(path, codecs()),
                      Catch::StartsWith(path.string() + ": offset 0: cannot open"));
    rf::test::writeFileBytes(path, "RFC");
    CHECK_THROWS_WITH(CheckpointReader(path, codecs()),
                      Catch::StartsWith(path.string() + ": offset 3:") &&
                          Catch::Contains("not a checkpoint"));
    rf::test::writeFileBytes(path, "PF\n1 1\n-1\n");
    CHECK_THROWS_WITH(CheckpointReader(path, codecs()),
                      Catch::StartsWith(path.string() + ": offset 0: not a checkpoint"));
    rf::test::writeFileBytes(path, std::string("RFCK\x05\0\0\0", 8) + endRecord(0, 0));
    CHECK_THROWS_WITH(CheckpointReader(path, codecs()),
                      Catch::StartsWith(path.string() + ": offset 4:") &&
                          Catch::Contains("version 5, this build reads versions 2 to 4"));
}

TEST_CASE("checkpoint records with a valid CRC but wrong contents are rejected at their offset",
          "[engine][checkpoint]") {
    rf::test::TempDir dir("checkpoint");
    const fs::path path = dir / "unit.ckpt";
    const std::string head = fileHeader() + record('S', streamBody(0, ""));
    const std::string at = std::to_string(head.size());

    SECTION("a chunk of an undeclared stream") {
        std::string body;
        putU32(body, 1);
        putStr(body, std::string(kNoteKind));
        putU64(body, 0);
        putU64(body, 0);
        rf::test::writeFileBytes(path, head + record('C', body) + endRecord(1, 1));
        requireRejected(path, "offset " + at + ": chunk record: stream index 1 was not declared");
    }
    SECTION("a stream index out of order") {
        rf::test::writeFileBytes(path, head + record('S', streamBody(5, "v")) + endRecord(2, 0));
        requireRejected(path, "offset " + at + ": stream record: stream index 5, expected 1");
    }
    SECTION("a stream name declared twice") {
        rf::test::writeFileBytes(path, head + record('S', streamBody(1, "")) + endRecord(2, 0));
        requireRejected(path, "offset " + at + ": stream record: stream '' is declared twice");
    }
    SECTION("end counts that disagree with the records") {
        rf::test::writeFileBytes(path, head + endRecord(1, 7));
        requireRejected(path, "offset " + at + ": end record counts 1 streams and 7 chunks, but "
                                               "the file holds 1 and 0");
    }
    SECTION("an unknown record type") {
        rf::test::writeFileBytes(path, head + record('X', "") + endRecord(1, 0));
        requireRejected(path, "offset " + at + ": unknown record type 88");
    }
    SECTION("a body length far beyond the file, without allocating it") {
        std::string bad = record('S', streamBody(1, "v"));
        bad[1] = bad[2] = bad[3] = bad[4] = '\xFF';
        rf::test::writeFileBytes(path, head + bad + endRecord(2, 0));
        requireRejected(path, "offset " + at + ": record body of 4294967295 bytes runs past");
    }
    SECTION("a raw size no zstd frame of that size can hold") {
        std::string body;
        putU32(body, 0);
        putStr(body, std::string(kNoteKind));
        putU64(body, 1ull << 40);
        putU64(body, 4);
        body += "abcd";
        rf::test::writeFileBytes(path, head + record('C', body) + endRecord(1, 1));
        requireRejected(path, "raw size 1099511627776 cannot come from a zstd frame of 4 bytes");
    }
    // A 16 KiB frame of 512 MiB in RLE blocks: within zstd's bound, but beyond the budget and
    // beyond the largest chunk the engine writes; refused before anything is allocated.
    SECTION("a raw size beyond the reader's room") {
        std::string body;
        putU32(body, 0);
        putStr(body, std::string(kNoteKind));
        const std::string frame = rleZstdFrame(512);
        putU64(body, 512ull << 20);
        putU64(body, frame.size());
        body += frame;
        REQUIRE(frame.size() < 17000);
        rf::test::writeFileBytes(path, head + record('C', body) + endRecord(1, 1));
        // The reader's room, as a budget names it (CheckpointShards: the budget's limit).
        requireRejected(path,
                        "offset " + at + ": chunk record: raw size 536870912 is more than the "
                        "memory budget can hold (64.0 MiB)",
                        64ull << 20);
        // The same frame over the engine's own largest chunk, whatever the room.
        std::string huge;
        putU32(huge, 0);
        putStr(huge, std::string(kNoteKind));
        const std::string bigFrame = rleZstdFrame(2048);
        putU64(huge, 2048ull << 20);
        putU64(huge, bigFrame.size());
        huge += bigFrame;
        rf::test::writeFileBytes(path, head + record('C', huge) + endRecord(1, 1));
        requireRejected(path, "raw size 2147483648 is more than the largest chunk the engine "
                              "writes (1.00 GiB); nothing was allocated for it");
    }
    // A record as long as the file allows, but longer than any chunk within the reader's room
    // can be written: refused from its length, before its body is read into memory.
    SECTION("a record body longer than the reader's room can take") {
        std::string body;
        putU32(body, 0);
        putStr(body, std::string(kNoteKind));
        putU64(body, 4);
        putU64(body, 200u << 10);
        body += std::string(200u << 10, 'a');
        rf::test::writeFileBytes(path, head + record('C', body) + endRecord(1, 1));
        requireRejected(path,
                        "offset " + at + ": record body of " + std::to_string(body.size()) +
                            " bytes is more than a chunk of at most 64.0 KiB (what the memory "
                            "budget can hold) can take; nothing was allocated for it",
                        64u << 10);
        // Within the room it is read, and refused for what its frame holds.
        requireRejected(path, "offset " + at + ": chunk record: zstd frame declares no valid "
                              "content size");
    }
    SECTION("a frame that is not zstd") {
        std::string body;
        putU32(body, 0);
        putStr(body, std::string(kNoteKind));
        putU64(body, 4);
        putU64(body, 4);
        body += "abcd";
        rf::test::writeFileBytes(path, head + record('C', body) + endRecord(1, 1));
        requireRejected(path, "zstd frame declares no valid content size");
    }
    SECTION("a payload kind without a codec") {
        std::string body;
        putU32(body, 0);
        putStr(body, "mystery");
        putU64(body, 0);
        putU64(body, 0);
        rf::test::writeFileBytes(path, head + record('C', body) + endRecord(1, 1));
        requireRejected(path, "offset " + at + ": chunk record:");
    }
}

TEST_CASE("checkpoint append on a full disk names the file, the offset and the bytes wanted, "
          "and publishes nothing",
          "[engine][checkpoint]") {
    rf::test::TempDir dir("checkpoint");
    rf::test::TmpfsMount mount(dir.path(), "1m");
    if (!mount.isMounted()) {
        WARN("not run: cannot mount a tmpfs on " << dir.path() << ": " << mount.error());
        return;
    }
    const fs::path path = dir / "unit.ckpt";
    {
        CheckpointWriter writer(path);
        const std::uint32_t own = writer.declareStream("", streamInfo("", 0, 0));
        std::mt19937 rng(7);
        std::vector<std::uint8_t> noise(2u << 20);
        for (auto& b : noise) b = static_cast<std::uint8_t>(rng() & 0xFF);
        const Note incompressible(kNoteKind, "noise", std::move(noise));
        CHECK_THROWS_WITH(writer.append(own, incompressible),
                          Catch::StartsWith(path.string() + ":") &&
                              Catch::Contains("at offset") && Catch::Contains("more bytes"));
        CHECK_THROWS_AS(writer.commit(), std::logic_error);
    }
    CHECK(fileNames(dir.path()).empty());
}

TEST_CASE("checkpoint with any flipped byte or any truncation is rejected naming the file, "
          "never misread",
          "[engine][checkpoint][fuzz]") {
    rf::test::TempDir dir("checkpoint");
    const fs::path original = dir / "unit.ckpt";
    const fs::path damaged = dir / "damaged.ckpt";
    writeSample(original);
    const std::string bytes = rf::test::readFileBytes(original);
    const std::vector<std::string> expected = readAll(original);
    REQUIRE(expected == expectedSample());

    // @return whether reading threw; a read that succeeds must give exactly the original.
    auto isRejected = [&](const std::string& contents) {
        rf::test::writeFileBytes(damaged, contents);
        try {
            const auto items = readAll(damaged);
            CHECK(items == expected);
            return false;
        } catch (const rf::RuntimeError& e) {
            INFO(e.what());
            CHECK_THAT(e.what(), Catch::StartsWith(damaged.string() + ": offset "));
            return true;
        }
    };

    std::mt19937_64 rng(20240611);
    std::uniform_int_distribution<std::size_t> offsetOf(0, bytes.size() - 1);
    std::uniform_int_distribution<int> flipOf(1, 255);
    int flipsRejected = 0;
    for (int i = 0; i < 300; ++i) {
        std::string flipped = bytes;
        const std::size_t at = offsetOf(rng);
        flipped[at] = static_cast<char>(flipped[at] ^ flipOf(rng));
        INFO("flip at offset " << at);
        flipsRejected += isRejected(flipped) ? 1 : 0;
    }
    // A CRC-32C catches every error burst of up to 32 bits, so every flip must be caught.
    CHECK(flipsRejected == 300);

    for (int i = 0; i < 50; ++i) {
        const std::size_t length = offsetOf(rng);
        INFO("truncated to " << length << " bytes");
        CHECK(isRejected(bytes.substr(0, length)));
    }
}

TEST_CASE("checkpoint index: each stream's records read by offset give what a front-to-back read "
          "gives, and an index that points elsewhere is rejected",
          "[engine][checkpoint][index]") {
    rf::test::TempDir dir("checkpoint");
    const fs::path path = dir / "unit.ckpt";
    writeSample(path);
    const std::vector<std::string> sequential = readAll(path);

    CheckpointReader reader(path, codecs());
    const rf::CheckpointIndex index = reader.readIndex();
    REQUIRE(index.size() == 4);
    CHECK(index[0].relativeName.empty());
    CHECK(index[1].relativeName == "voxel_0_0_0");
    CHECK(index[2].relativeName == "voxel_1_0_0");
    CHECK(index[3].relativeName == "voxel_2_0_0");
    CHECK(index[0].chunkRecords.size() == 3);
    CHECK(index[1].chunkRecords.size() == 2);
    CHECK(index[2].chunkRecords.size() == 1);
    CHECK(index[3].chunkRecords.empty());
    // Stream by stream: its record, then its chunks in order, as the front-to-back read has them.
    for (std::uint32_t i = 0; i < index.size(); ++i) {
        INFO("stream " << i);
        const CheckpointItem declared = reader.readStreamAt(index[i].streamRecord, i);
        CHECK(std::find(sequential.begin(), sequential.end(), describe(declared)) !=
              sequential.end());
        std::vector<std::string> chunks;
        for (std::uint64_t at : index[i].chunkRecords) {
            CheckpointItem item;
            item.type = CheckpointItem::Type::Chunk;
            item.streamIndex = i;
            item.payload = reader.readChunkAt(at, i);
            chunks.push_back(describe(item));
        }
        std::vector<std::string> expected;
        for (const auto& line : sequential)
            if (line.rfind("C " + std::to_string(i) + " ", 0) == 0) expected.push_back(line);
        CHECK(chunks == expected);
    }
    // A chunk read as another stream's, or a stream record where a chunk is expected.
    CHECK_THROWS_WITH(reader.readChunkAt(index[1].chunkRecords[0], 0),
                      Catch::StartsWith(path.string() + ": offset " +
                                        std::to_string(index[1].chunkRecords[0]) + ":") &&
                          Catch::Contains("lists this chunk under stream 0"));
    CHECK_THROWS_WITH(reader.readChunkAt(index[1].streamRecord, 1),
                      Catch::Contains("no chunk record here"));
    CHECK_THROWS_WITH(reader.readStreamAt(index[2].streamRecord, 1),
                      Catch::Contains("stream index 2, expected 1"));

    // The writer hands out the same index it writes.
    {
        CheckpointWriter writer(dir / "again.ckpt");
        const std::uint32_t a = writer.declareStream("a", streamInfo("", 0, 0));
        writer.append(a, *note("x", 10, 1));
        writer.append(a, *note("y", 10, 2));
        const rf::CheckpointIndex written = writer.index();
        writer.commit();
        CheckpointReader again(dir / "again.ckpt", codecs());
        const rf::CheckpointIndex read = again.readIndex();
        REQUIRE(read.size() == 1);
        CHECK(read[0].chunkRecords == written[0].chunkRecords);
        CHECK(read[0].streamRecord == written[0].streamRecord);
    }

    // An end record that places the index elsewhere (a valid CRC, so only the offset is wrong).
    std::string bytes = rf::test::readFileBytes(path);
    const std::size_t endAt = bytes.size() - 33;
    std::string body = bytes.substr(endAt + 5, 24);
    body[16] = static_cast<char>(body[16] + 1);
    std::string end = std::string(1, 'E') + bytes.substr(endAt + 1, 4) + body;
    const std::uint32_t crc = rf::crc32c(end.data(), end.size());
    for (int k = 0; k < 4; ++k) end += static_cast<char>(crc >> (8 * k));
    rf::test::writeFileBytes(path, bytes.substr(0, endAt) + end);
    CheckpointReader broken(path, codecs());
    CHECK_THROWS_WITH(broken.readIndex(), Catch::StartsWith(path.string() + ": offset ") &&
                                              Catch::Contains("where there is none"));
}

TEST_CASE("checkpoint index by bucket: some buckets' entries are those of the whole index in "
          "them, read with a fraction of its bytes, and a version-3 index is filtered alike",
          "[engine][checkpoint][index]") {
    rf::test::TempDir dir("checkpoint");
    const fs::path path = dir / "unit.ckpt";
    {
        CheckpointWriter writer(path);
        const std::uint32_t own = writer.declareStream("", streamInfo("scan_a", 0, 0));
        writer.append(own, *note("own", 10, 1));
        for (int i = 0; i < 2000; ++i) {
            const std::uint32_t s = writer.declareStream(
                "voxel_" + std::to_string(i % 40) + "_" + std::to_string(i / 40) + "_0",
                streamInfo("", 0, 0));
            for (int c = 0; c < 8; ++c) writer.append(s, *note("", 1, static_cast<std::uint8_t>(c)));
        }
        writer.commit();
    }
    CheckpointReader whole(path, codecs());
    const rf::CheckpointIndex all = whole.readIndex();
    REQUIRE(all.size() == 2001);
    for (std::uint32_t i = 0; i < all.size(); ++i) CHECK(all[i].streamIndex == i);

    constexpr std::uint32_t kParts = 64;
    std::size_t seen = 0;
    for (std::uint32_t part = 0; part < kParts; ++part) {
        CheckpointReader reader(path, codecs());
        const rf::CheckpointIndex some =
            reader.readIndex([&](std::uint32_t bucket) { return bucket % kParts == part; });
        std::vector<const rf::CheckpointStreamIndex*> expected;
        for (const auto& s : all)
            if (rf::shardBucketOf(rf::groupNameOf(s.relativeName)) % kParts == part)
                expected.push_back(&s);
        REQUIRE(some.size() == expected.size());
        for (std::size_t k = 0; k < some.size(); ++k) {
            CHECK(some[k].streamIndex == expected[k]->streamIndex);
            CHECK(some[k].relativeName == expected[k]->relativeName);
            CHECK(some[k].streamRecord == expected[k]->streamRecord);
            CHECK(some[k].chunkRecords == expected[k]->chunkRecords);
        }
        seen += some.size();
        // Its buckets, the index record and the end record: far less than the whole index.
        CHECK(reader.bytesFetched() * 8 < whole.bytesFetched());
    }
    CHECK(seen == all.size());
    // The own stream and every chunk are still read front to back as before.
    CHECK(readAll(path).size() == 2001 + 1 + 2000 * 8);

    // A version-3 file (one index record of every stream): the same entries, filtered by name.
    std::string v3 = std::string("RFCK") + std::string("\x03\0\0\0", 4);
    std::vector<std::uint64_t> at;
    for (const std::string name : {"", "voxel_0_0_0", "voxel_1_0_0"}) {
        at.push_back(v3.size());
        v3 += record('S', streamBody(static_cast<std::uint32_t>(at.size() - 1), name));
    }
    std::string index;
    putU64(index, 3);
    for (std::size_t i = 0; i < 3; ++i) {
        putU32(index, 0);
        putStr(index, i == 0 ? "" : "voxel_" + std::to_string(i - 1) + "_0_0");
        putU64(index, at[i]);
        putU64(index, 0);
    }
    const std::uint64_t indexAt = v3.size();
    v3 += record('X', index);
    std::string end;
    putU64(end, 3);
    putU64(end, 0);
    putU64(end, indexAt);
    v3 += record('E', end);
    rf::test::writeFileBytes(dir / "v3.ckpt", v3);
    CheckpointReader old(dir / "v3.ckpt", codecs());
    CHECK(old.readIndex().size() == 3);
    const std::uint32_t wanted = rf::shardBucketOf("voxel_1_0_0");
    const rf::CheckpointIndex one =
        old.readIndex([&](std::uint32_t bucket) { return bucket == wanted; });
    REQUIRE(one.size() == 1);
    CHECK(one[0].streamIndex == 2);
    CHECK(one[0].relativeName == "voxel_1_0_0");
    CHECK(one[0].streamRecord == at[2]);
}

namespace {

/// What a sink was told: the last figure and the largest.
struct HeldLog {
    std::uint64_t last = 0, most = 0;
    rf::BufferBytesSink sink() {
        return [this](std::uint64_t bytes) {
            last = bytes;
            most = std::max(most, bytes);
        };
    }
};

} // namespace

TEST_CASE("checkpoint buffers: the writer tells what a chunk's serialization and compressed bound "
          "hold while it is appended, and gives them back after",
          "[engine][checkpoint]") {
    rf::test::TempDir dir("ckpt-held");
    const fs::path path = dir / "unit.rfck";
    constexpr std::size_t kChunk = 6u << 20;
    HeldLog log;
    {
        CheckpointWriter writer(path, 1, log.sink());
        const std::uint64_t idle = log.last;
        CHECK(idle > 0);          // the zstd context and the record buffer
        CHECK(idle < (2u << 20));
        const std::uint32_t own = writer.declareStream("", streamInfo("hdr", 1, kChunk));
        writer.append(own, *note("big", kChunk, 7));
        // The serialization (the payload's bytes) and the frame's bound were held at once.
        CHECK(log.most >= 2 * kChunk);
        CHECK(log.last < (2u << 20));
        writer.commit();
    }
    HeldLog readLog;
    {
        CheckpointReader reader(path, codecs(), rf::kMaxStoredChunkBytes, readLog.sink());
        std::uint64_t chunks = 0;
        while (std::optional<CheckpointItem> item = reader.next())
            if (item->type == CheckpointItem::Type::Chunk) {
                ++chunks;
                CHECK(item->payload->bytes() >= kChunk);
                // The record's compressed body and its serialization, read back at once.
                CHECK(readLog.most >= kChunk + kChunk / 2);
                CHECK(readLog.last < (512u << 10));
            }
        CHECK(chunks == 1);
    }
}

TEST_CASE("checkpoint buffers: a chunk too large for the format is refused without keeping its "
          "serialization",
          "[engine][checkpoint]") {
    // Its serialization is refused only once it is made; the writer must not hold it after.
    struct Liar final : rf::Payload {
        rf::ChunkKind kind() const override { return kNoteKind; }
        std::size_t bytes() const override { return 16; }
        std::uint64_t points() const override { return 0; }
        void serialize(std::vector<std::byte>& out) const override {
            out.resize(static_cast<std::size_t>(rf::kMaxStoredChunkBytes) + 1);
        }
    };
    rf::test::TempDir dir("ckpt-held-big");
    HeldLog log;
    CheckpointWriter writer(dir / "unit.rfck", 1, log.sink());
    const std::uint32_t own = writer.declareStream("", streamInfo("", 0, 0));
    CHECK_THROWS_WITH(writer.append(own, Liar{}),
                      Catch::Contains("more than the largest chunk a checkpoint holds"));
    CHECK(log.most > rf::kMaxStoredChunkBytes);
    CHECK(log.last < (2u << 20));
}
