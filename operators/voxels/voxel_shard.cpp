/// @file
/// @brief VoxelInfo and VoxelShard: construction checks, serialization, halo assembly.
#include "operators/voxels/voxel_shard.h"

#include "engine/errors.h"

#include <algorithm>
#include <climits>
#include <limits>
#include <stdexcept>
#include <string>
#include <type_traits>

namespace rf {

namespace {

// Points travel as raw bytes; this layout is the wire format.
static_assert(sizeof(ShardPoint) == 28 && std::is_trivially_copyable_v<ShardPoint>);

void writeBox(ByteWriter& w, const Box3& box) {
    for (double v : box.min) w.f64(v);
    for (double v : box.max) w.f64(v);
}

void readBox(ByteReader& r, Box3& box) {
    for (double& v : box.min) v = r.f64();
    for (double& v : box.max) v = r.f64();
}

void writeInfo(ByteWriter& w, const VoxelInfo& info) {
    w.u32((info.scan ? 1u : 0u) | (info.isOutside ? 2u : 0u) | (info.hasLevel() ? 4u : 0u));
    if (info.scan) {
        std::vector<std::byte> scan;
        info.scan->serialize(scan);
        w.u64(scan.size());
        w.raw(scan.data(), scan.size());
    }
    w.u32(static_cast<std::uint32_t>(info.voxel.x));
    w.u32(static_cast<std::uint32_t>(info.voxel.y));
    w.u32(static_cast<std::uint32_t>(info.voxel.z));
    writeBox(w, info.extendedBox);
    writeBox(w, info.ownBox);
    w.u64(info.scans.size());
    for (const auto& name : info.scans) w.str(name);
    if (info.hasLevel()) {
        w.str(info.level);
        w.f64(info.levelErrorM);
    }
}

std::shared_ptr<VoxelInfo> readInfo(ByteReader& r, const char* kind) {
    auto info = std::make_shared<VoxelInfo>();
    const std::uint32_t flags = r.u32();
    if (flags != 0 && flags != 1 && flags != 3 && flags != 4)
        throw RuntimeError(std::string("malformed ") + kind + " payload: flags " +
                           std::to_string(flags) + " must be 0 (merged voxel), 1 (a scan's "
                           "voxel), 3 (a scan's points outside the grid) or 4 (a level of a "
                           "merged voxel)");
    info->isOutside = (flags & 2u) != 0;
    if ((flags & 1u) != 0) {
        const std::uint64_t scanBytes = r.u64();
        // Checked before allocating: the length comes from untrusted bytes.
        if (scanBytes > r.remaining())
            throw RuntimeError(std::string("malformed ") + kind + " payload: scan_info length " +
                               std::to_string(scanBytes) + " exceeds the " +
                               std::to_string(r.remaining()) + " bytes left");
        std::vector<std::byte> scan(static_cast<std::size_t>(scanBytes));
        r.raw(scan.data(), scan.size());
        info->scan = ScanInfo::decode(scan);
    }
    info->voxel.x = static_cast<std::int32_t>(r.u32());
    info->voxel.y = static_cast<std::int32_t>(r.u32());
    info->voxel.z = static_cast<std::int32_t>(r.u32());
    readBox(r, info->extendedBox);
    readBox(r, info->ownBox);
    const std::uint64_t names = r.u64();
    // Each name takes at least its 4-byte length, so this bounds the reservation.
    if (names > r.remaining() / sizeof(std::uint32_t))
        throw RuntimeError(std::string("malformed ") + kind + " payload: " +
                           std::to_string(names) + " scan names cannot fit in the " +
                           std::to_string(r.remaining()) + " bytes left");
    info->scans.reserve(static_cast<std::size_t>(names));
    for (std::uint64_t k = 0; k < names; ++k) info->scans.push_back(r.str());
    if ((flags & 4u) != 0) {
        info->level = r.str();
        info->levelErrorM = r.f64();
        if (info->level.empty() || !(info->levelErrorM >= 0))
            throw RuntimeError(std::string("malformed ") + kind + " payload: level '" +
                               info->level + "' with error " + std::to_string(info->levelErrorM) +
                               " m; a level needs a name and an error >= 0");
    }
    return info;
}

bool isBefore(const ShardPoint& a, const ShardPoint& b) {
    return a.j < b.j || (a.j == b.j && a.i < b.i);
}

bool isSameShard(const VoxelInfo& a, const VoxelInfo& b) {
    if (a.voxel != b.voxel || a.isOutside != b.isOutside || !a.scan != !b.scan) return false;
    return !a.scan || a.scan->name == b.scan->name;
}

const VoxelShard& asNeighbour(const Payload* p) {
    const auto* shard = dynamic_cast<const VoxelShard*>(p);
    if (!shard)
        throw std::logic_error("VoxelShard::withHalo: a neighbour band is not a voxel_shard");
    return *shard;
}

} // namespace

void VoxelInfo::serialize(std::vector<std::byte>& out) const {
    ByteWriter w(out);
    writeInfo(w, *this);
}

std::shared_ptr<const VoxelInfo> VoxelInfo::decode(std::span<const std::byte> bytes) {
    ByteReader r(bytes);
    auto info = readInfo(r, "voxel_info");
    if (r.remaining() != 0)
        throw RuntimeError("malformed voxel_info payload: " + std::to_string(r.remaining()) +
                           " trailing bytes");
    return info;
}

VoxelShard::VoxelShard(std::shared_ptr<const VoxelInfo> info, std::int64_t firstRow, int rows,
                       std::uint64_t firstRank, std::vector<ShardPoint> points,
                       std::size_t haloAbovePoints, std::size_t haloBelowPoints)
    : mInfo(std::move(info)), mFirstRow(firstRow), mRows(rows), mFirstRank(firstRank),
      mPoints(std::move(points)), mHaloAbove(haloAbovePoints), mHaloBelow(haloBelowPoints) {
    if (!mInfo || !mInfo->scan) throw std::invalid_argument("VoxelShard: no VoxelInfo or ScanInfo");
    const ScanInfo& scan = *mInfo->scan;
    if (rows < 0 || firstRow < 0 || firstRow + rows > scan.height)
        throw std::invalid_argument("VoxelShard: rows [" + std::to_string(firstRow) + ", " +
                                    std::to_string(firstRow + rows) +
                                    ") lie outside the scan's rows [0, " +
                                    std::to_string(scan.height) + ")");
    if (mHaloAbove > mPoints.size() || mHaloBelow > mPoints.size() - mHaloAbove)
        throw std::invalid_argument("VoxelShard: " + std::to_string(mHaloAbove) + " halo-above + " +
                                    std::to_string(mHaloBelow) + " halo-below points exceed the " +
                                    std::to_string(mPoints.size()) + " stored");
    if (mFirstRank < mHaloAbove)
        throw std::invalid_argument("VoxelShard: first rank " + std::to_string(mFirstRank) +
                                    " leaves no rank for " + std::to_string(mHaloAbove) +
                                    " halo-above points");
    const std::size_t ownEnd = mPoints.size() - mHaloBelow;
    for (std::size_t k = 0; k < mPoints.size(); ++k) {
        const ShardPoint& p = mPoints[k];
        const bool isAbove = k < mHaloAbove, isOwn = !isAbove && k < ownEnd;
        const std::int64_t lo = isAbove ? 0 : isOwn ? firstRow : firstRow + rows;
        const std::int64_t hi = isAbove ? firstRow : isOwn ? firstRow + rows : scan.height;
        if (p.j < lo || p.j >= hi || p.i < 0 || p.i >= scan.width)
            throw std::invalid_argument(
                "VoxelShard: point " + std::to_string(k) + " at (i " + std::to_string(p.i) +
                ", j " + std::to_string(p.j) + ") must have j in [" + std::to_string(lo) + ", " +
                std::to_string(hi) + ") and i in [0, " + std::to_string(scan.width) + ")");
        if (k > 0 && !isBefore(mPoints[k - 1], p))
            throw std::invalid_argument("VoxelShard: point " + std::to_string(k) +
                                        " is not after point " + std::to_string(k - 1) +
                                        " in (j, i) order");
    }
}

std::span<const ShardPoint> VoxelShard::ownPoints() const {
    return std::span<const ShardPoint>(mPoints).subspan(mHaloAbove,
                                                        mPoints.size() - mHaloAbove - mHaloBelow);
}

PayloadPtr VoxelShard::withHalo(const std::vector<const Payload*>& above,
                                const std::vector<const Payload*>& below, int halo) const {
    if (halo < 0) throw std::invalid_argument("VoxelShard::withHalo: negative halo");
    const std::int64_t aboveFirst = mFirstRow - halo;
    const std::int64_t belowEnd = mFirstRow + mRows + static_cast<std::int64_t>(halo);
    const auto own = ownPoints();

    // Halo points get ranks by position (storedPoints()[k] = firstRank - haloAbove + k), which is
    // right only if they are the ranks just before and just after ours: the tail of the pieces
    // above and the head of the pieces below. Anything else is an engine or emitter bug.
    std::vector<std::span<const ShardPoint>> aboveParts;  // nearest first
    std::uint64_t nextRank = mFirstRank;                  // rank the next part up must end at
    for (auto it = above.rbegin(); it != above.rend(); ++it) {
        const VoxelShard& n = asNeighbour(*it);
        if (!isSameShard(n.info(), *mInfo)) continue;
        const auto nOwn = n.ownPoints();
        const auto first = std::find_if(nOwn.begin(), nOwn.end(), [&](const ShardPoint& p) {
            return p.j >= aboveFirst && p.j < mFirstRow;
        });
        const auto start = static_cast<std::size_t>(first - nOwn.begin());
        if (start == nOwn.size()) continue;
        const auto tail = nOwn.subspan(start);
        if (tail.back().j >= mFirstRow || n.firstRank() + nOwn.size() != nextRank)
            throw std::logic_error("VoxelShard::withHalo: the piece above (rows " +
                                   std::to_string(n.firstRow()) + "+" +
                                   std::to_string(n.rowCount()) + ", ranks " +
                                   std::to_string(n.firstRank()) + "+" +
                                   std::to_string(nOwn.size()) +
                                   ") does not end just before this one (rows " +
                                   std::to_string(mFirstRow) + "+" + std::to_string(mRows) +
                                   ", first rank " + std::to_string(mFirstRank) + ")");
        aboveParts.push_back(tail);
        nextRank = n.firstRank() + start;
    }

    std::vector<std::span<const ShardPoint>> belowParts;  // nearest first
    nextRank = mFirstRank + own.size();                   // rank the next part down must start at
    for (const Payload* p : below) {
        const VoxelShard& n = asNeighbour(p);
        if (!isSameShard(n.info(), *mInfo)) continue;
        const auto nOwn = n.ownPoints();
        const auto end = std::find_if(nOwn.begin(), nOwn.end(), [&](const ShardPoint& q) {
            return q.j >= belowEnd;
        });
        const auto count = static_cast<std::size_t>(end - nOwn.begin());
        if (count == 0) continue;
        const auto head = nOwn.first(count);
        if (head.front().j < mFirstRow + mRows || n.firstRank() != nextRank)
            throw std::logic_error("VoxelShard::withHalo: the piece below (rows " +
                                   std::to_string(n.firstRow()) + "+" +
                                   std::to_string(n.rowCount()) + ", first rank " +
                                   std::to_string(n.firstRank()) +
                                   ") does not start just after this one (rows " +
                                   std::to_string(mFirstRow) + "+" + std::to_string(mRows) +
                                   ", ranks " + std::to_string(mFirstRank) + "+" +
                                   std::to_string(own.size()) + ")");
        belowParts.push_back(head);
        nextRank += count;
    }

    std::vector<ShardPoint> points;
    std::size_t haloAbove = 0, haloBelow = 0;
    for (const auto& part : aboveParts) haloAbove += part.size();
    for (const auto& part : belowParts) haloBelow += part.size();
    points.reserve(haloAbove + own.size() + haloBelow);
    for (auto it = aboveParts.rbegin(); it != aboveParts.rend(); ++it)
        points.insert(points.end(), it->begin(), it->end());
    points.insert(points.end(), own.begin(), own.end());
    for (const auto& part : belowParts) points.insert(points.end(), part.begin(), part.end());
    return std::make_shared<const VoxelShard>(mInfo, mFirstRow, mRows, mFirstRank,
                                              std::move(points), haloAbove, haloBelow);
}

void VoxelShard::serialize(std::vector<std::byte>& out) const {
    ByteWriter w(out);
    writeInfo(w, *mInfo);
    w.u64(static_cast<std::uint64_t>(mFirstRow));
    w.u32(static_cast<std::uint32_t>(mRows));
    w.u64(mFirstRank);
    w.u64(mHaloAbove);
    w.u64(mHaloBelow);
    w.u64(mPoints.size());
    w.raw(mPoints.data(), mPoints.size() * sizeof(ShardPoint));
}

PayloadPtr VoxelShard::decode(std::span<const std::byte> bytes) {
    ByteReader r(bytes);
    std::shared_ptr<const VoxelInfo> info = readInfo(r, "voxel_shard");
    const std::uint64_t firstRow = r.u64();
    const std::uint32_t rows = r.u32();
    const std::uint64_t firstRank = r.u64();
    const std::uint64_t haloAbove = r.u64();
    const std::uint64_t haloBelow = r.u64();
    const std::uint64_t count = r.u64();
    if (firstRow > static_cast<std::uint64_t>(std::numeric_limits<std::int64_t>::max()) ||
        rows > static_cast<std::uint32_t>(INT_MAX))
        throw RuntimeError("malformed voxel_shard payload: first row " + std::to_string(firstRow) +
                           " or row count " + std::to_string(rows) + " out of range");
    // Divide rather than multiply: count comes from untrusted bytes and must not overflow.
    if (r.remaining() % sizeof(ShardPoint) != 0 || r.remaining() / sizeof(ShardPoint) != count)
        throw RuntimeError("malformed voxel_shard payload: " + std::to_string(count) +
                           " points need " + std::to_string(count) + " * " +
                           std::to_string(sizeof(ShardPoint)) + " bytes, " +
                           std::to_string(r.remaining()) + " left");
    std::vector<ShardPoint> points(static_cast<std::size_t>(count));
    r.raw(points.data(), points.size() * sizeof(ShardPoint));
    try {
        return std::make_shared<const VoxelShard>(
            std::move(info), static_cast<std::int64_t>(firstRow), static_cast<int>(rows), firstRank,
            std::move(points), static_cast<std::size_t>(haloAbove),
            static_cast<std::size_t>(haloBelow));
    } catch (const std::invalid_argument& e) {
        throw RuntimeError(std::string("malformed voxel_shard payload: ") + e.what());
    }
}

} // namespace rf
