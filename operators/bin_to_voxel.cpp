/// @file
/// @brief `bin_to_voxel` (seed §3.4.1, §4.3.2): each return pixel into every big voxel whose
/// extended box holds it, streamed as one sub-stream per (scan, voxel).
#include "operators/bin_to_voxel.h"

#include "engine/errors.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <optional>
#include <stdexcept>
#include <string>

namespace rf {

namespace {

// Per piece, besides its points: the VoxelShard, a VoxelInfo if the voxel is new, their
// shared_ptr control blocks, a map node in the operator, the result pair; and before those
// exist, binTile()'s count, hash slots and target pointer of the voxel (see TileIndex).
constexpr std::size_t kPieceOverheadBytes = sizeof(VoxelShard) + sizeof(VoxelInfo) + 256;
// Per voxel entry held between calls: the map node, the VoxelInfo and its control block.
constexpr std::size_t kVoxelEntryBytes = sizeof(VoxelInfo) + 128;

/// process()'s result for release(): binTile()'s pieces and outside points of one tile, where
/// the tile's own rows are, and its counts. The engine keeps it in memory, under the tile's
/// workingBytes() reservation, until release() has taken it: it is never queued, spilled or
/// checkpointed, so it has no wire format.
struct BinnedTile final : Payload {
    using Pieces = std::vector<std::pair<VoxelKey, std::vector<ShardPoint>>>;

    BinnedTile(std::shared_ptr<const ScanInfo> tileScan, std::int64_t tileFirstRow,
               int tileRowCount, Pieces tilePieces, std::vector<ShardPoint> tileOutside,
               BinCounts tileCounts)
        : scan(std::move(tileScan)), firstRow(tileFirstRow), rowCount(tileRowCount),
          pieces(std::move(tilePieces)), outside(std::move(tileOutside)), counts(tileCounts),
          mBytes(heapBytes()) {}
    BinnedTile(const BinnedTile&) = default;

    ChunkKind kind() const override { return BinToVoxel::kBinnedTileKind; }
    /// As made by process(), also after release() has moved the points out (they then belong to
    /// the shards, which the same reservation holds).
    std::size_t bytes() const override { return mBytes; }
    std::uint64_t points() const override { return counts.binned + outside.size(); }
    /// @throw std::logic_error always: nothing ever needs the bytes of a binned tile.
    void serialize(std::vector<std::byte>& out) const override {
        (void)out;
        throw std::logic_error("bin_to_voxel: a binned tile is internal to the operator and "
                               "cannot be serialized");
    }

    std::shared_ptr<const ScanInfo> scan;
    std::int64_t firstRow = 0;
    int rowCount = 0;
    Pieces pieces;
    std::vector<ShardPoint> outside;
    BinCounts counts;

private:
    std::size_t heapBytes() const {
        std::size_t total = sizeof(BinnedTile) + pieces.capacity() * sizeof(Pieces::value_type) +
                            outside.capacity() * sizeof(ShardPoint);
        for (const auto& piece : pieces) total += piece.second.capacity() * sizeof(ShardPoint);
        return total;
    }

    std::size_t mBytes;
};

// The binned tile itself and its control block, beyond its vectors (which the per-return and
// per-piece terms cover); workingBytes() adds it once per tile, also for a tile without returns.
constexpr std::size_t kBinnedTileBytes = sizeof(BinnedTile) + 64;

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

/// The voxels of one return, as VoxelGrid::voxelsContaining gives them: the first index along
/// each axis, and per axis whether the next one holds it too (mask bits 0, 1, 2 for x, y, z);
/// the voxels are the product, in (x, y, z) order. Neighbouring returns mostly share theirs.
struct VoxelSet {
    std::int32_t x = 0, y = 0, z = 0;
    std::uint32_t mask = 0;
    bool operator==(const VoxelSet&) const = default;
};
/// VoxelSet::mask of a return in no voxel (x, y, z are then 0).
constexpr std::uint32_t kOutsideMask = 8;
/// Matches no return's set.
constexpr VoxelSet kNoSet{0, 0, 0, kOutsideMask + 1};

/// The set of return p, in VoxelGrid::voxelsContaining's order of work: y only if x holds
/// some voxel, z only if y does (so the same exceptions come from the same axes).
[[gnu::always_inline]] inline VoxelSet setOf(const VoxelLocator& locator, const float* p) {
    VoxelSet set;
    const int nx = locator.axis(0, p[0], set.x);
    const int ny = nx != 0 ? locator.axis(1, p[1], set.y) : 0;
    const int nz = ny != 0 ? locator.axis(2, p[2], set.z) : 0;
    if (nz == 0) return VoxelSet{0, 0, 0, kOutsideMask};
    set.mask = static_cast<std::uint32_t>((nx - 1) | (ny - 1) << 1 | (nz - 1) << 2);
    return set;
}

/// How many voxels hold the returns of `set` (0 for kOutsideMask).
int voxelCount(const VoxelSet& set) {
    if (set.mask == kOutsideMask) return 0;
    return 1 << ((set.mask & 1u) + ((set.mask >> 1) & 1u) + ((set.mask >> 2) & 1u));
}

/// The voxels of `set` in (x, y, z) order. @return how many (0..8).
int keysOf(const VoxelSet& set, VoxelKey out[8]) {
    if (set.mask == kOutsideMask) return 0;
    const std::int32_t nx = 1 + static_cast<std::int32_t>(set.mask & 1u);
    const std::int32_t ny = 1 + static_cast<std::int32_t>((set.mask >> 1) & 1u);
    const std::int32_t nz = 1 + static_cast<std::int32_t>((set.mask >> 2) & 1u);
    int n = 0;
    for (std::int32_t a = 0; a < nx; ++a)
        for (std::int32_t b = 0; b < ny; ++b)
            for (std::int32_t c = 0; c < nz; ++c)
                out[n++] = VoxelKey{set.x + a, set.y + b, set.z + c};
    return n;
}

/// Consecutive returns of the tile's own rows (in image order, across rows) with one set.
struct Run {
    VoxelSet set;
    std::uint32_t length = 0;
};

/// A voxel the tile's returns touch and how many of them it holds.
struct VoxelCount {
    VoxelKey key;
    std::size_t count = 0;
};

/// binTile's first pass. Counts every voxel's returns (per run of one set, not per return) and
/// keeps the runs in image order for the second pass, so that it need not locate the returns
/// again: a tile has few runs (about 1 per 100 returns on a 4.2 m grid at full resolution).
///
/// Memory, so that workingBytes() stays an upper bound without a term for it: the runs are
/// kept only while they take at most half the room that the returns seen so far leave in
/// workingBytes()'s 8 points per return (a return in n voxels leaves 8 - n points' room, about
/// 7 in real scans; counted with the vector's growth, which may hold 3 runs' room per run while
/// it moves); past that (only on inputs where nearly every return is in 8 voxels) the second
/// pass locates the remaining returns again. The voxel counts and their hash table (while they
/// grow, at most 3 x 24 bytes and 6 slots of 4 bytes per voxel; 16 slots at least) fit, with the
/// result's pair and target pointer per piece, in the 256 bytes workingBytes() allows each
/// piece besides its objects (which process() only makes after binTile() has freed all this).
class TileIndex {
public:
    /// @param keepsOutside whether the returns in no voxel become points (one each).
    explicit TileIndex(bool keepsOutside) : mOutsidePoints(keepsOutside ? 1 : 0) {}

    /// One more return, in `set`.
    [[gnu::always_inline]] void add(const VoxelSet& set) {
        if (set == mRun.set && mRun.length != kMaxRun) {
            ++mRun.length;
            return;
        }
        closeRun();
        mRun = Run{set, 1};
    }

    /// Closes the last run; then voxels() is sorted by key and runs() is final.
    void finish() {
        closeRun();
        mRun = Run{kNoSet, 0};
        std::sort(mVoxels.begin(), mVoxels.end(),
                  [](const VoxelCount& a, const VoxelCount& b) { return a.key < b.key; });
    }

    /// Every voxel touched, with its count; ascending after finish().
    const std::vector<VoxelCount>& voxels() const { return mVoxels; }
    /// The first runs of the tile's returns (all of them, unless memory ran short).
    const std::vector<Run>& runs() const { return mRuns; }

private:
    static constexpr std::uint32_t kMaxRun = std::numeric_limits<std::uint32_t>::max();

    void closeRun() {
        if (mRun.length == 0) return;
        const int n = voxelCount(mRun.set);
        mSparePoints += std::uint64_t{mRun.length} *
                        static_cast<std::uint64_t>(8 - (n == 0 ? mOutsidePoints : n));
        if (mKeepsRuns) {
            // Room for the runs while the vector grows: its old and new blocks, 3 runs per run.
            const std::uint64_t need = 3 * (std::uint64_t{mRuns.size()} + 1) * sizeof(Run);
            if (2 * need <= mSparePoints * sizeof(ShardPoint)) mRuns.push_back(mRun);
            else mKeepsRuns = false;
        }
        VoxelKey keys[8];
        keysOf(mRun.set, keys);
        for (int k = 0; k < n; ++k) countOf(keys[k]) += mRun.length;
    }

    static std::size_t hashOf(const VoxelKey& key) {
        std::uint64_t h = static_cast<std::uint32_t>(key.x) * 0x9E3779B97F4A7C15ull;
        h ^= static_cast<std::uint32_t>(key.y) * 0xC2B2AE3D27D4EB4Full;
        h ^= static_cast<std::uint32_t>(key.z) * 0x165667B19E3779F9ull;
        return static_cast<std::size_t>(h ^ (h >> 29));
    }

    /// The count of `key`, added at 0 if new (open addressing, linear probing, load <= 1/2).
    std::size_t& countOf(const VoxelKey& key) {
        if (mTable.empty()) mTable.assign(16, 0);
        std::size_t mask = mTable.size() - 1;
        std::size_t at = hashOf(key) & mask;
        while (mTable[at] != 0) {
            VoxelCount& v = mVoxels[mTable[at] - 1];
            if (v.key == key) return v.count;
            at = (at + 1) & mask;
        }
        mVoxels.push_back(VoxelCount{key, 0});
        mTable[at] = static_cast<std::uint32_t>(mVoxels.size());
        if (2 * mVoxels.size() > mTable.size()) {
            std::vector<std::uint32_t> bigger(2 * mTable.size(), 0);
            mask = bigger.size() - 1;
            for (std::size_t k = 0; k < mVoxels.size(); ++k) {
                at = hashOf(mVoxels[k].key) & mask;
                while (bigger[at] != 0) at = (at + 1) & mask;
                bigger[at] = static_cast<std::uint32_t>(k + 1);
            }
            mTable = std::move(bigger);
        }
        return mVoxels.back().count;
    }

    const int mOutsidePoints;
    std::vector<VoxelCount> mVoxels;
    std::vector<std::uint32_t> mTable;  ///< index into mVoxels + 1, 0 = empty
    std::vector<Run> mRuns;
    bool mKeepsRuns = true;
    std::uint64_t mSparePoints = 0;     ///< workingBytes()'s point room the returns leave
    Run mRun{kNoSet, 0};                ///< the open run (none while its length is 0)
};

/// Return pixels of the tile's own rows.
std::size_t countReturns(const ImageTile& tile) {
    const auto width = static_cast<std::size_t>(tile.width());
    std::size_t returns = 0;
    for (int r = 0; r < tile.rowCount(); ++r) {
        const float* p = tile.row(r);
        // isReturn() without its short circuit, so the loop has no branch.
        for (std::size_t i = 0; i < width; ++i, p += 3)
            returns += static_cast<std::size_t>((p[0] != 0.0f) | (p[1] != 0.0f) | (p[2] != 0.0f));
    }
    return returns;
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
                      "a grid file from write_grid (the dynamic grid's first pass): its "
                      "origin, size and counts replace those given here; empty = none",
                      std::nullopt),
                paramSpec("normal_reach", ParamType::Double, kDefaultNormalReach, "m",
                      "image neighbours farther than this from a point are a depth edge and do "
                      "not shape its normal (normals weight and orient merge's distances)",
                      1e-6),
            },
        .concurrency = Concurrency::ParallelOrdered,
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
    const std::size_t returns = countReturns(tile);
    const std::size_t voxels = static_cast<std::size_t>(mGrid.counts[0]) *
                               static_cast<std::size_t>(mGrid.counts[1]) *
                               static_cast<std::size_t>(mGrid.counts[2]);
    const std::size_t pieces = std::min(8 * returns, voxels);
    // binTile()'s own scratch fits in this (see TileIndex), and so do, as the scratch is freed
    // by then, the binned tile's vectors and then the shards and headers release() makes.
    return 8 * returns * sizeof(ShardPoint) + pieces * kPieceOverheadBytes + kBinnedTileBytes;
}

void BinToVoxel::process(const Chunk& in, Emitter& out) {
    const auto& tile = in.as<ImageTile>();
    BinCounts counts;
    std::vector<ShardPoint> outside;
    auto pieces = binTile(tile, mGrid, &counts, mNormalReach, mSendsOutside ? &outside : nullptr);
    out.emit(std::make_shared<const BinnedTile>(tile.scanPtr(), tile.firstRow(), tile.rowCount(),
                                                std::move(pieces), std::move(outside), counts));
}

void BinToVoxel::release(PayloadPtr partial, Emitter& out) {
    const auto* seen = dynamic_cast<const BinnedTile*>(partial.get());
    if (!seen)
        throw std::logic_error("bin_to_voxel: release() got a '" +
                               std::string(partial ? partial->kind() : "null") +
                               "' payload instead of its binned tile");
    // The engine hands over its only reference, so the points move into the shards: a copy
    // would need bytes that the tile's reservation does not hold. (The object was made
    // non-const, so writing through the cast is sound.) A caller that keeps a reference gets
    // the points copied and its payload left as it was.
    std::shared_ptr<BinnedTile> binned;
    if (partial.use_count() == 1)
        binned = std::const_pointer_cast<BinnedTile>(
            std::static_pointer_cast<const BinnedTile>(std::move(partial)));
    else
        binned = std::make_shared<BinnedTile>(*seen);
    partial.reset();
    for (auto& [key, points] : binned->pieces) {
        VoxelState& state = mVoxels[key];
        if (!state.info) {
            auto info = std::make_shared<VoxelInfo>();
            info->scan = binned->scan;
            info->voxel = key;
            info->extendedBox = mGrid.extendedBox(key);
            info->ownBox = mGrid.ownBox(key);
            state.info = std::move(info);
        }
        const std::uint64_t firstRank = state.pointsSent;
        state.pointsSent += points.size();
        out.emitToSubstream(key.name(), state.info,
                            std::make_shared<const VoxelShard>(state.info, binned->firstRow,
                                                               binned->rowCount, firstRank,
                                                               std::move(points), 0, 0));
    }
    if (!binned->outside.empty()) {
        if (!mOutside.info) {
            auto info = std::make_shared<VoxelInfo>();
            info->scan = binned->scan;
            info->isOutside = true;
            const double inf = std::numeric_limits<double>::infinity();
            info->extendedBox = Box3{{-inf, -inf, -inf}, {inf, inf, inf}};
            info->ownBox = info->extendedBox;
            mOutside.info = std::move(info);
        }
        const std::uint64_t firstRank = mOutside.pointsSent;
        mOutside.pointsSent += binned->outside.size();
        out.emitToSubstreamOn(kOutsidePort, std::string(VoxelInfo::kOutsideName), mOutside.info,
                              std::make_shared<const VoxelShard>(mOutside.info, binned->firstRow,
                                                                 binned->rowCount, firstRank,
                                                                 std::move(binned->outside), 0, 0));
    }
    out.count("returns_in", binned->counts.returns);
    out.count("binned_points", binned->counts.binned);
    out.count("outside_points", binned->counts.outside);
}

std::vector<std::pair<VoxelKey, std::vector<ShardPoint>>> binTile(const ImageTile& tile,
                                                                  const VoxelGrid& grid,
                                                                  BinCounts* counts,
                                                                  double normalReach,
                                                                  std::vector<ShardPoint>* outside) {
    const VoxelLocator locator(grid);
    const auto width = static_cast<std::size_t>(tile.width());
    const int rows = tile.rowCount();
    // Two passes, so each piece's vector is allocated once at its exact size: workingBytes()
    // and the pieces' bytes() then tell the budget the truth. The first locates every return
    // and counts its voxels' points, keeping the voxel sets as runs; the second makes each
    // point once, in image order, and appends it to the pieces of its set.
    TileIndex index(outside != nullptr);
    BinCounts seen;
    for (int r = 0; r < rows; ++r) {
        const float* row = tile.row(r);
        for (std::size_t i = 0; i < width; ++i) {
            const float* p = row + 3 * i;
            if (!isReturn(p)) continue;
            ++seen.returns;
            const VoxelSet set = setOf(locator, p);
            const int n = voxelCount(set);
            if (n == 0) ++seen.outside;
            seen.binned += static_cast<std::uint64_t>(n);
            index.add(set);
        }
    }
    index.finish();
    if (counts) *counts = seen;
    if (outside) outside->reserve(static_cast<std::size_t>(seen.outside));

    const std::vector<VoxelCount>& voxels = index.voxels();
    std::vector<std::pair<VoxelKey, std::vector<ShardPoint>>> pieces;
    pieces.reserve(voxels.size());
    std::vector<std::vector<ShardPoint>*> targets;
    targets.reserve(voxels.size());
    for (const VoxelCount& v : voxels) {
        pieces.emplace_back(v.key, std::vector<ShardPoint>());
        pieces.back().second.reserve(v.count);
        targets.push_back(&pieces.back().second);
    }

    // The returns again, in the same order: each takes the set of the run it falls in (or, past
    // the kept runs, is located again); the pieces of a set are looked up when the set changes.
    const Run* run = index.runs().data();
    const Run* const runsEnd = run + index.runs().size();
    std::uint32_t left = run != runsEnd ? run->length : 0;
    VoxelSet current = kNoSet;
    std::vector<ShardPoint>* currentTargets[8] = {};
    int currentCount = 0;
    for (int r = 0; r < rows; ++r) {
        const float* row = tile.row(r);
        const float* levels = tile.intensityRow(r);
        const auto j = static_cast<std::int32_t>(tile.firstRow() + r);
        const RowNormals normals(tile, r, normalReach);
        for (std::size_t i = 0; i < width; ++i) {
            const float* p = row + 3 * i;
            if (!isReturn(p)) continue;
            if (left == 0 && run != runsEnd) left = ++run != runsEnd ? run->length : 0;
            VoxelSet set;
            if (left != 0) {
                --left;
                set = run->set;
            } else {
                set = setOf(locator, p);
            }
            if (!(set == current)) {
                current = set;
                VoxelKey keys[8];
                currentCount = keysOf(set, keys);
                for (int k = 0; k < currentCount; ++k) {
                    const auto at = std::lower_bound(
                        voxels.begin(), voxels.end(), keys[k],
                        [](const VoxelCount& v, const VoxelKey& key) { return v.key < key; });
                    currentTargets[k] = targets[static_cast<std::size_t>(at - voxels.begin())];
                }
            }
            if (currentCount == 0 && !outside) continue;
            const auto normal = packNormalInline(normals.at(static_cast<std::int64_t>(i)));
            const std::uint16_t level = levels ? packIntensity(levels[i]) : 0;
            const ShardPoint point{static_cast<std::int32_t>(i), j, p[0], p[1], p[2],
                                   normal[0], normal[1], normal[2], level};
            if (currentCount == 0) {
                outside->push_back(point);
                continue;
            }
            for (int k = 0; k < currentCount; ++k) currentTargets[k]->push_back(point);
        }
    }
    return pieces;
}

} // namespace rf
