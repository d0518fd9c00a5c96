/// @file
/// @brief rangeflow-parts-index-bench: what one voxels part spends on bin's shard indexes before
/// it merges, on synthetic checkpoints shaped like bin's (S scans, each with V voxel sub-streams
/// of C chunks, neighbouring scans sharing most voxels): every checkpoint's index read, its
/// shards registered and the groups formed as the engine does it (CheckpointShards), once with
/// every entry (what each voxels part did before the index was filed by bucket) and once with
/// the entries of part 1 of N's buckets only. Prints per N the bytes read, the shards
/// registered and the median seconds (wall and CPU) of R runs of each, page cache warm.
///
///   rangeflow-parts-index-bench DIR [--scans S] [--voxels V] [--chunks C] [--runs R]
#include "engine/checkpoint_shards.h"
#include "engine/memory_budget.h"
#include "engine/run_part.h"
#include "engine/shard_bucket.h"
#include "engine/stream_checkpoint.h"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <iostream>
#include <string>
#include <vector>

namespace {

/// A few bytes: the index, not the payloads, is what is measured.
struct TinyPayload final : rf::Payload {
    rf::ChunkKind kind() const override { return "bench_tiny"; }
    std::size_t bytes() const override { return sizeof(TinyPayload); }
    void serialize(std::vector<std::byte>& out) const override { out.resize(out.size() + 8); }
};

struct Figures {
    double wall = 0, cpu = 0;
    std::uint64_t bytes = 0, shards = 0, groups = 0;
};

Figures loadIndexes(const std::vector<std::filesystem::path>& files, int part, int count) {
    const rf::PayloadCodecs codecs;
    rf::MemoryBudget budget(std::uint64_t{1} << 30, 1);
    rf::CheckpointShards shards(budget, 0, 0);
    const auto wall = std::chrono::steady_clock::now();
    const std::clock_t cpu = std::clock();
    Figures f;
    rf::WantsBucket wants;
    if (part > 0)
        wants = [&](std::uint32_t bucket) { return rf::bucketSliceOf(bucket, count) == part; };
    for (std::size_t s = 0; s < files.size(); ++s) {
        std::uint64_t bytes = 0;
        const rf::CheckpointIndex index = rf::readShardIndex(files[s], codecs, wants, bytes);
        f.bytes += bytes;
        shards.add({files[s], "scan_" + std::to_string(s), "key", 0}, index,
                   [](const std::string& member) { return member.substr(member.rfind('/') + 1); });
    }
    const auto groups = shards.takeGroups();
    f.groups = groups.size();
    for (const auto& [name, members] : groups) f.shards += members.size();
    f.cpu = static_cast<double>(std::clock() - cpu) / CLOCKS_PER_SEC;
    f.wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall).count();
    return f;
}

double median(std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return v[v.size() / 2];
}

} // namespace

int main(int argc, char** argv) {
    if (argc < 2) {
        std::cerr << "usage: rangeflow-parts-index-bench DIR [--scans S] [--voxels V] [--chunks C] "
                     "[--runs R]\n";
        return 2;
    }
    const std::filesystem::path dir = argv[1];
    int scans = 120, voxels = 400, chunks = 4, runs = 5;
    for (int i = 2; i + 1 < argc; i += 2) {
        const std::string flag = argv[i];
        const int value = std::stoi(argv[i + 1]);
        if (flag == "--scans") scans = value;
        else if (flag == "--voxels") voxels = value;
        else if (flag == "--chunks") chunks = value;
        else if (flag == "--runs") runs = value;
        else {
            std::cerr << "rangeflow-parts-index-bench: unknown flag " << flag << "\n";
            return 2;
        }
    }
    std::filesystem::create_directories(dir);
    std::vector<std::filesystem::path> files;
    const TinyPayload tiny;
    for (int s = 0; s < scans; ++s) {
        files.push_back(dir / ("scan_" + std::to_string(s) + ".rfck"));
        rf::CheckpointWriter writer(files.back());
        writer.declareStream("", rf::StreamInfo{});
        // Scan s sees voxels s*V/8 .. s*V/8 + V - 1 of a ring of them: neighbours share most.
        for (int v = 0; v < voxels; ++v) {
            const int id = (s * voxels / 8 + v) % (scans * voxels / 8 + voxels);
            const std::uint32_t stream = writer.declareStream(
                "voxel_" + std::to_string(id % 40) + "_" + std::to_string(id / 40 % 40) + "_" +
                    std::to_string(id / 1600),
                rf::StreamInfo{});
            for (int c = 0; c < chunks; ++c) writer.append(stream, tiny);
        }
        writer.commit();
    }
    std::printf("%d checkpoints of %d voxel shards of %d chunks each in %s\n", scans, voxels,
                chunks, dir.c_str());
    for (const int count : {1, 4, 16, 64}) {
        std::vector<double> wholeWall, wholeCpu, ownWall, ownCpu;
        Figures whole, own;
        for (int r = 0; r < runs; ++r) {
            whole = loadIndexes(files, 0, count);
            wholeWall.push_back(whole.wall);
            wholeCpu.push_back(whole.cpu);
            own = loadIndexes(files, 1, count);
            ownWall.push_back(own.wall);
            ownCpu.push_back(own.cpu);
        }
        std::printf("part 1 of %2d: every entry: %9llu bytes read, %7llu shards in %5llu groups, "
                    "%.4f s wall, %.4f CPU s | its buckets: %9llu bytes, %7llu shards in %5llu "
                    "groups, %.4f s wall, %.4f CPU s\n",
                    count, static_cast<unsigned long long>(whole.bytes),
                    static_cast<unsigned long long>(whole.shards),
                    static_cast<unsigned long long>(whole.groups), median(wholeWall),
                    median(wholeCpu), static_cast<unsigned long long>(own.bytes),
                    static_cast<unsigned long long>(own.shards),
                    static_cast<unsigned long long>(own.groups), median(ownWall), median(ownCpu));
    }
    return 0;
}
