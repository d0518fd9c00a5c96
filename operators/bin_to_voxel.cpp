/// @file
/// @brief `bin_to_voxel` (seed §3.4.1, §4.3.2): each return pixel into every big voxel whose
/// extended box holds it, streamed as one sub-stream per (scan, voxel).
#include "operators/bin_to_voxel.h"

#include "engine/errors.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <fstream>
#include <array>
#include <cmath>
#include <limits>
#include <optional>
#include <string>

namespace rf {

namespace {

// Per piece, besides its points: the VoxelShard, a VoxelInfo if the voxel is new, their
// shared_ptr control blocks, a map node in the kernel and one in the operator, the result pair.
constexpr std::size_t kPieceOverheadBytes = sizeof(VoxelShard) + sizeof(VoxelInfo) + 256;
// Per voxel entry held between calls: the map node, the VoxelInfo and its control block.
constexpr std::size_t kVoxelEntryBytes = sizeof(VoxelInfo) + 128;

std::array<double, 3> readOrigin(const Params& params) {
    const std::vector<double>& v = params.getDoubleList("origin");
    if (v.size() != 3)
        throw ParamError("origin", "expected 3 numbers (x, y, z), got " + std::to_string(v.size()));
    for (double c : v)
        if (!std::isfinite(c)) throw ParamError("origin", "every number must be finite");
    return {v[0], v[1], v[2]};
}

std::array<std::int32_t, 3> readCounts(const Params& params) {
    const std::vector<double>& v = params.getDoubleList("counts");
    if (v.size() != 3)
        throw ParamError("counts", "expected 3 whole numbers (x, y, z), got " +
                                       std::to_string(v.size()));
    std::array<std::int32_t, 3> counts{};
    std::int64_t voxels = 1;
    for (std::size_t a = 0; a < 3; ++a) {
        if (!(v[a] >= 1 && v[a] <= BinToVoxel::kMaxCount) || v[a] != std::floor(v[a]))
            throw ParamError("counts", "value " + formatParamValue(v[a]) +
                                           " must be a whole number 1.." +
                                           std::to_string(BinToVoxel::kMaxCount));
        counts[a] = static_cast<std::int32_t>(v[a]);
        voxels *= counts[a];
    }
    if (voxels > BinToVoxel::kMaxVoxels)
        throw ParamError("counts", std::to_string(voxels) + " voxels in all; at most " +
                                       std::to_string(BinToVoxel::kMaxVoxels) + " are allowed");
    return counts;
}

/// measure_extent's output: origin, size, counts.
void readGridFile(const std::string& path, VoxelGrid& grid) {
    std::ifstream in(path);
    if (!in)
        throw ParamError("grid_file", "cannot open '" + path + "'; run the first pass " +
                                          "(measure_extent, e.g. graphs/extent.yaml) to make it");
    auto fail = [&](const std::string& what) {
        throw ParamError("grid_file", "'" + path + "': " + what +
                                          "; expected measure_extent's {\"origin\": [x, y, z], "
                                          "\"size\": s, \"counts\": [nx, ny, nz], ...}");
    };
    nlohmann::json doc;
    try {
        doc = nlohmann::json::parse(in);
    } catch (const nlohmann::json::parse_error& e) {
        fail(std::string("not JSON (") + e.what() + ")");
    }
    const auto triple = [&](const char* key) {
        if (!doc.contains(key) || !doc[key].is_array() || doc[key].size() != 3)
            fail(std::string("no '") + key + "' list of 3 numbers");
        std::array<double, 3> v{};
        for (std::size_t a = 0; a < 3; ++a) {
            if (!doc[key][a].is_number()) fail(std::string("'") + key + "' holds a non-number");
            v[a] = doc[key][a].get<double>();
        }
        return v;
    };
    grid.origin = triple("origin");
    const auto counts = triple("counts");
    for (std::size_t a = 0; a < 3; ++a) {
        if (!(counts[a] >= 1 && counts[a] <= BinToVoxel::kMaxCount) || counts[a] != std::floor(counts[a]))
            fail("counts must be whole numbers 1.." + std::to_string(BinToVoxel::kMaxCount));
        grid.counts[a] = static_cast<std::int32_t>(counts[a]);
    }
    if (counts[0] * counts[1] * counts[2] > double(BinToVoxel::kMaxVoxels))
        fail("more than " + std::to_string(BinToVoxel::kMaxVoxels) + " voxels");
    if (!doc.contains("size") || !doc["size"].is_number()) fail("no 'size' number");
    grid.sizeMeters = doc["size"].get<double>();
}

} // namespace

OperatorSpec BinToVoxel::spec() {
    return OperatorSpec{
        .op = "bin_to_voxel",
        .summary = "sort return pixels into overlapping big voxels, one sub-stream per voxel; the "
                   "returns in none on port 'outside'",
        .inputs = {{"in", kImageTileKind}},
        .outputs = {{"out", kVoxelShardKind}, {"outside", kVoxelShardKind}},
        .params =
            {
                paramSpec("origin", ParamType::DoubleList, std::vector<double>{0, 0, 0}, "m",
                      "minimum corner of voxel 0_0_0, in the frame after adjust_frame",
                      std::nullopt),
                paramSpec("size", ParamType::Double, 4.2, "m",
                      "edge of a big voxel (seed §4.3.2: 4.2)", 1e-6),
                paramSpec("counts", ParamType::DoubleList, std::vector<double>{8, 5, 17}, "",
                      "voxels along x, y, z: whole numbers >= 1 (seed: 8, 5, 17, voxel_0_0_0 to "
                      "voxel_7_4_16)",
                      std::nullopt),
                paramSpec("overlap", ParamType::Double, 0.05, "m",
                      "margin added on every side of a voxel; a return within it of a face also "
                      "goes to the neighbour (seed §3.4.1); must be < size / 2",
                      0.0),
                paramSpec("grid_file", ParamType::String, std::string(), "input file",
                      "a grid file from measure_extent (the dynamic grid's first pass): its "
                      "origin, size and counts replace those given here; empty = none",
                      std::nullopt),
                paramSpec("normal_reach", ParamType::Double, kDefaultNormalReach, "m",
                      "image neighbours farther than this from a point are a depth edge and do "
                      "not shape its normal (normals weight and orient merge's distances)",
                      1e-6),
            },
        .concurrency = Concurrency::Serial,
        .gather = Gather::PerStream,
        .makesSubstreams = true,
    };
}

BinToVoxel::BinToVoxel(const Params& params) {
    mGrid.origin = readOrigin(params);
    mGrid.counts = readCounts(params);
    mGrid.sizeMeters = params.getDouble("size");
    if (params.has("grid_file") && !params.getString("grid_file").empty())
        readGridFile(params.getString("grid_file"), mGrid);
    if (!(mGrid.sizeMeters > 0) || !std::isfinite(mGrid.sizeMeters))
        throw ParamError("size", "value " + formatParamValue(mGrid.sizeMeters) +
                                     " must be a finite number > 0");
    mGrid.overlapMeters = params.getDouble("overlap");
    mNormalReach = params.getDouble("normal_reach");
    if (!(mGrid.overlapMeters >= 0 && mGrid.overlapMeters < mGrid.sizeMeters / 2))
        throw ParamError("overlap", "value " + formatParamValue(mGrid.overlapMeters) +
                                        " must be >= 0 and < size / 2 = " +
                                        formatParamValue(mGrid.sizeMeters / 2));
}

StreamInfo BinToVoxel::open(const StreamInfo& in, Context& ctx) {
    (void)scanInfoOf(in);
    mSendsOutside = ctx.isOutputConnected(kOutsidePort);
    StreamInfo out = in;
    out.expectedChunks = 0;
    out.expectedPoints = 0;
    return out;
}

std::size_t BinToVoxel::heldBytesBound(const StreamInfo& in) const {
    (void)in;
    const auto voxels = static_cast<std::size_t>(mGrid.counts[0]) *
                        static_cast<std::size_t>(mGrid.counts[1]) *
                        static_cast<std::size_t>(mGrid.counts[2]);
    return voxels * kVoxelEntryBytes;
}

std::size_t BinToVoxel::workingBytes(const Chunk& in) const {
    const auto& tile = in.as<ImageTile>();
    const auto width = static_cast<std::size_t>(tile.width());
    std::size_t returns = 0;
    for (int r = 0; r < tile.rowCount(); ++r) {
        const float* p = tile.row(r);
        for (std::size_t i = 0; i < width; ++i) returns += isReturn(p + 3 * i) ? 1 : 0;
    }
    const std::size_t voxels = static_cast<std::size_t>(mGrid.counts[0]) *
                               static_cast<std::size_t>(mGrid.counts[1]) *
                               static_cast<std::size_t>(mGrid.counts[2]);
    const std::size_t pieces = std::min(8 * returns, voxels);
    return 8 * returns * sizeof(ShardPoint) + pieces * kPieceOverheadBytes;
}

void BinToVoxel::process(const Chunk& in, Emitter& out) {
    const auto& tile = in.as<ImageTile>();
    BinCounts counts;
    std::vector<ShardPoint> outside;
    auto pieces = binTile(tile, mGrid, &counts, mNormalReach, mSendsOutside ? &outside : nullptr);
    for (auto& [key, points] : pieces) {
        VoxelState& state = mVoxels[key];
        if (!state.info) {
            auto info = std::make_shared<VoxelInfo>();
            info->scan = tile.scanPtr();
            info->voxel = key;
            info->extendedBox = mGrid.extendedBox(key);
            info->ownBox = mGrid.ownBox(key);
            state.info = std::move(info);
        }
        const std::uint64_t firstRank = state.pointsSent;
        state.pointsSent += points.size();
        out.emitToSubstream(key.name(), state.info,
                            std::make_shared<const VoxelShard>(state.info, tile.firstRow(),
                                                               tile.rowCount(), firstRank,
                                                               std::move(points), 0, 0));
    }
    if (!outside.empty()) {
        if (!mOutside.info) {
            auto info = std::make_shared<VoxelInfo>();
            info->scan = tile.scanPtr();
            info->isOutside = true;
            const double inf = std::numeric_limits<double>::infinity();
            info->extendedBox = Box3{{-inf, -inf, -inf}, {inf, inf, inf}};
            info->ownBox = info->extendedBox;
            mOutside.info = std::move(info);
        }
        const std::uint64_t firstRank = mOutside.pointsSent;
        mOutside.pointsSent += outside.size();
        out.emitToSubstreamOn(kOutsidePort, std::string(VoxelInfo::kOutsideName), mOutside.info,
                              std::make_shared<const VoxelShard>(mOutside.info, tile.firstRow(),
                                                                 tile.rowCount(), firstRank,
                                                                 std::move(outside), 0, 0));
    }
    out.count("returns_in", counts.returns);
    out.count("binned_points", counts.binned);
    out.count("outside_points", counts.outside);
}

std::vector<std::pair<VoxelKey, std::vector<ShardPoint>>> binTile(const ImageTile& tile,
                                                                  const VoxelGrid& grid,
                                                                  BinCounts* counts,
                                                                  double normalReach,
                                                                  std::vector<ShardPoint>* outside) {
    const auto width = static_cast<std::size_t>(tile.width());
    VoxelKey keys[8];
    // Two passes, counting then filling, so each piece's vector is allocated once at its exact
    // size: workingBytes() and the pieces' bytes() then tell the budget the truth.
    std::map<VoxelKey, std::size_t> sizes;
    BinCounts seen;
    for (int r = 0; r < tile.rowCount(); ++r) {
        const float* row = tile.row(r);
        for (std::size_t i = 0; i < width; ++i) {
            const float* p = row + 3 * i;
            if (!isReturn(p)) continue;
            ++seen.returns;
            const int n = grid.voxelsContaining(p, keys);
            if (n == 0) ++seen.outside;
            seen.binned += static_cast<std::uint64_t>(n);
            for (int k = 0; k < n; ++k) ++sizes[keys[k]];
        }
    }
    if (counts) *counts = seen;
    if (outside) outside->reserve(static_cast<std::size_t>(seen.outside));

    std::vector<std::pair<VoxelKey, std::vector<ShardPoint>>> pieces;
    pieces.reserve(sizes.size());
    std::map<VoxelKey, std::vector<ShardPoint>*> slots;
    for (const auto& [key, size] : sizes) {
        pieces.emplace_back(key, std::vector<ShardPoint>());
        pieces.back().second.reserve(size);
        slots.emplace_hint(slots.end(), key, &pieces.back().second);
    }
    for (int r = 0; r < tile.rowCount(); ++r) {
        const float* row = tile.row(r);
        const float* levels = tile.intensityRow(r);
        const auto j = static_cast<std::int32_t>(tile.firstRow() + r);
        for (std::size_t i = 0; i < width; ++i) {
            const float* p = row + 3 * i;
            if (!isReturn(p)) continue;
            const int n = grid.voxelsContaining(p, keys);
            if (n == 0 && !outside) continue;
            const auto normal = packNormal(gridNormal(tile, r, static_cast<std::int64_t>(i),
                                                      normalReach));
            const std::uint16_t level = levels ? packIntensity(levels[i]) : 0;
            if (n == 0)
                outside->push_back(ShardPoint{static_cast<std::int32_t>(i), j, p[0], p[1], p[2],
                                              normal[0], normal[1], normal[2], level});
            for (int k = 0; k < n; ++k)
                slots.find(keys[k])->second->push_back(ShardPoint{static_cast<std::int32_t>(i), j,
                                                                  p[0], p[1], p[2], normal[0],
                                                                  normal[1], normal[2], level});
        }
    }
    return pieces;
}

} // namespace rf
