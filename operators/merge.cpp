/// @file
/// @brief `merge` (seed §3.5, §4.4): held voxel input → TSDF on the global lattice, slab by slab
/// when it must → owned cubes' triangles.
#include "operators/merge.h"

#include "engine/errors.h"
#include "operators/mesh/iso_surface.h"
#include "operators/mesh/mesh_piece.h"
#include "operators/mesh/tsdf_volume.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>
#include <utility>
#include <vector>

namespace rf {

namespace {

// A voxel's TSDF is never given less than this, whatever the budget: below it slabs get so thin
// that replaying the input dominates.
constexpr std::uint64_t kMinBlockMemory = 1ull << 20;
// Per touched sample, besides the grids: the extractor's candidate list and vertex map.
constexpr std::uint64_t kExtractBytesPerSample = 16;
// Faces per emitted mesh piece: about 1.6 MiB of vertices and faces.
constexpr std::size_t kFacesPerPiece = std::size_t{1} << 16;

std::string metres(double m) {
    char text[32];
    std::snprintf(text, sizeof text, "%.4g m", m);
    return text;
}

/// Cube indices whose min corner lies in [lo, hi): the half-open own box on the lattice.
std::int32_t firstCubeAtOrAbove(double coordinate, double resolution, const std::string& what) {
    const double index = std::ceil(coordinate / resolution);
    if (!(std::abs(index) < double(1 << 19)))
        throw RuntimeError(what + " at " + metres(coordinate) + " is beyond the fine lattice's " +
                           "range of ±2^19 steps of " + metres(resolution) +
                           "; move the grid nearer the origin or raise resolution");
    return static_cast<std::int32_t>(index);
}

/// coordinate / resolution, snapped to the nearest whole step when within a billionth of it,
/// and kept within ±2^20 steps (beyond the lattice's range, so still outside every voxel).
double stepsOf(double coordinate, double resolution) {
    const double steps = coordinate / resolution;
    const double nearest = std::round(steps);
    const double snapped =
        std::abs(steps - nearest) <= 1e-9 * std::max(1.0, std::abs(steps)) ? nearest : steps;
    return std::clamp(snapped, -double(1 << 20), double(1 << 20));
}

Box3 readExcludedBox(const Params& params, bool& given) {
    const std::vector<double>& lo = params.getDoubleList("exclude_min");
    const std::vector<double>& hi = params.getDoubleList("exclude_max");
    given = !lo.empty() || !hi.empty();
    Box3 box;
    if (!given) return box;
    for (const auto& [name, values] :
         {std::pair{"exclude_min", &lo}, std::pair{"exclude_max", &hi}}) {
        if (values->size() != 3)
            throw ParamError(name, "expected 3 numbers (x, y, z), got " +
                                       std::to_string(values->size()) +
                                       " (exclude_min and exclude_max go together)");
        for (double v : *values)
            if (!std::isfinite(v)) throw ParamError(name, "every number must be finite");
    }
    static constexpr const char* kAxes[3] = {"x", "y", "z"};
    for (std::size_t a = 0; a < 3; ++a) {
        box.min[a] = lo[a];
        box.max[a] = hi[a];
        if (!(lo[a] < hi[a]))
            throw ParamError("exclude_max", std::string(kAxes[a]) + " = " +
                                                formatParamValue(hi[a]) +
                                                " must be above exclude_min's " + kAxes[a] +
                                                " = " + formatParamValue(lo[a]));
    }
    return box;
}

} // namespace

LatticeBox cubesMeetingBox(const Box3& box, double resolution) {
    LatticeBox cubes;
    for (std::size_t a = 0; a < 3; ++a) {
        // Cube i spans [i, i + 1] steps: it meets (min, max) iff i + 1 > min and i < max.
        cubes.lo[a] = static_cast<std::int32_t>(std::floor(stepsOf(box.min[a], resolution)));
        cubes.hi[a] = static_cast<std::int32_t>(std::ceil(stepsOf(box.max[a], resolution))) - 1;
    }
    return cubes;
}

double mergeOverlapNeeded(const MergeSettings& s) {
    return s.truncation + s.resolution * (1.0 + std::sqrt(3.0) / 2.0) + 1e-6;
}

struct Merge::State {
    std::shared_ptr<const VoxelInfo> outInfo;
    LatticeBox ownedCubes;
    bool isSelected = true;
    std::unique_ptr<HoldBuffer> hold;
    std::uint64_t allowance = 0;
    std::uint64_t points = 0;
    std::uint64_t slabs = 0;
    std::uint64_t overBudgetLayers = 0;
    std::uint64_t withoutNormal = 0;
};

OperatorSpec Merge::spec() {
    OperatorSpec spec;
    spec.op = "merge";
    spec.summary = "merge every scan's points of a big voxel into one mesh (TSDF on a global "
                   "fine lattice, marching tetrahedra over the voxel's own cells)";
    spec.inputs = {{"points", kVoxelShardKind}};
    spec.outputs = {{"mesh", kMeshPieceKind}};
    spec.params = {
        paramSpec("resolution", ParamType::Double, 0.012, "m",
              "fine lattice spacing, the same for every voxel (seed: 1.2 cm)", 0.0005, 1.0),
        paramSpec("truncation", ParamType::Double, 0.04, "m",
              "signed distances are kept within ±this of each point; >= resolution and above the "
              "scans' noise",
              0.0005, 10.0),
        paramSpec("min_weight", ParamType::Double, 1.0, "",
              "samples seen with less total weight are not surface (a point at reference_range "
              "or nearer weighs 1)",
              0.0, 1e9),
        paramSpec("weighting", ParamType::String, std::string("range"), "",
              "angle_range: weight cos(viewing angle) x min(1, (reference_range / range)^2), as "
              "noise grows with range and with grazing angles; range: only the range factor; "
              "uniform: every point weighs 1",
              std::nullopt, std::nullopt, {"angle_range", "range", "uniform"}),
        paramSpec("distance", ParamType::String, std::string("point_to_plane"), "",
              "point_to_plane: signed distance from a sample to the plane of a point and its "
              "normal; projective: along the line of sight (VDBFusion)",
              std::nullopt, std::nullopt, {"point_to_plane", "projective"}),
        paramSpec("reference_range", ParamType::Double, 10.0, "m",
              "range up to which a point has full weight (weighting: range)", 0.01, 1e6),
        paramSpec("block_memory", ParamType::Size, std::int64_t{256} << 20, "bytes",
              "most memory one voxel's TSDF may use (capped at a quarter of the budget); a "
              "voxel that needs more is merged in z-slabs, with the same result",
              1 << 20, std::nullopt),
        paramSpec("voxels", ParamType::StringList, std::vector<std::string>{"all"}, "",
              "merge only these voxels, e.g. [voxel_3_1_0, voxel_4_1_0] or \"voxel_3_1_0,"
              "voxel_4_1_0\"; all = every voxel (a voxel re-merged alone gives the same bytes as "
              "in the full run)",
              std::nullopt, std::nullopt),
        paramSpec("exclude_min", ParamType::DoubleList, std::vector<double>{}, "m",
              "with exclude_max: the minimum corner [x, y, z] of a box left without surface "
              "(the lattice cubes meeting it are not extracted, so the mesh ends on its faces "
              "when they are multiples of resolution), e.g. a structure's grid box around its "
              "terrain; [] = none"),
        paramSpec("exclude_max", ParamType::DoubleList, std::vector<double>{}, "m",
              "the excluded box's maximum corner, above exclude_min on every axis; [] = none"),
    };
    spec.concurrency = Concurrency::Serial;
    spec.gather = Gather::BySubstreamName;
    return spec;
}

Merge::Merge(const Params& params) : mState(std::make_unique<State>()) {
    mSettings.resolution = params.getDouble("resolution");
    mSettings.truncation = params.getDouble("truncation");
    mSettings.minWeight = params.getDouble("min_weight");
    const std::string& weighting = params.getString("weighting");
    mSettings.rangeWeighting = weighting != "uniform";
    mSettings.angleWeighting = weighting == "angle_range";
    mSettings.pointToPlane = params.getString("distance") == "point_to_plane";
    mSettings.referenceRange = params.getDouble("reference_range");
    mSettings.blockMemory = params.getSize("block_memory");
    for (const std::string& item : params.getStringList("voxels")) {
        std::size_t start = 0;
        while (start <= item.size()) {
            std::size_t comma = item.find(',', start);
            if (comma == std::string::npos) comma = item.size();
            std::string name = item.substr(start, comma - start);
            name.erase(0, name.find_first_not_of(' '));
            name.erase(name.find_last_not_of(' ') + 1);
            if (name == "all") mMergesAll = true;
            else mSettings.onlyVoxels.push_back(name);
            start = comma + 1;
        }
    }
    if (mMergesAll) mSettings.onlyVoxels.clear();
    mSettings.excluded = readExcludedBox(params, mSettings.hasExcluded);
    if (mSettings.truncation < mSettings.resolution)
        throw ParamError("truncation", "must be at least resolution (" +
                                           metres(mSettings.resolution) + "), got " +
                                           metres(mSettings.truncation));
    for (const auto& name : mSettings.onlyVoxels) {
        VoxelKey key;
        if (std::sscanf(name.c_str(), "voxel_%d_%d_%d", &key.x, &key.y, &key.z) != 3 ||
            key.name() != name)
            throw ParamError("voxels", "'" + name + "' is not a voxel name like voxel_3_1_0");
    }
}

Merge::~Merge() = default;

StreamInfo Merge::open(const StreamInfo& in, Context& ctx) {
    auto first = std::dynamic_pointer_cast<const VoxelInfo>(in.header);
    if (!first || !first->scan)
        throw RuntimeError("stream '" + in.name + "' is not a voxel of bin_to_voxel shards (its " +
                           "header is " +
                           (in.header ? "'" + std::string(in.header->kind()) + "'" : "missing") +
                           "); merge takes bin_to_voxel's output");
    if (first->isOutside)
        throw RuntimeError("stream '" + in.name + "' holds points outside the voxel grid "
                           "(bin_to_voxel's 'outside' port), which have no voxel box to merge "
                           "in; take bin_to_voxel's 'out' port, or mesh the outside points with "
                           "triangulate and write_ply");
    std::vector<PayloadPtr> members = in.memberHeaders;
    if (members.empty()) members.push_back(in.header);
    auto out = std::make_shared<VoxelInfo>(*first);
    out->scan = nullptr;
    out->scans.clear();
    for (std::size_t k = 0; k < members.size(); ++k) {
        auto member = std::dynamic_pointer_cast<const VoxelInfo>(members[k]);
        const std::string name = k < in.memberNames.size() ? in.memberNames[k] : in.name;
        if (!member || !member->scan || !(member->voxel == first->voxel))
            throw RuntimeError("stream '" + name + "' gathered into '" + in.name +
                               "' is not a shard of " + first->voxel.name());
        if (std::find(out->scans.begin(), out->scans.end(), member->scan->name) == out->scans.end())
            out->scans.push_back(member->scan->name);
    }

    const double needed = mergeOverlapNeeded(mSettings);
    for (std::size_t a = 0; a < 3; ++a) {
        const double below = first->ownBox.min[a] - first->extendedBox.min[a];
        const double above = first->extendedBox.max[a] - first->ownBox.max[a];
        if (std::min(below, above) < needed)
            throw RuntimeError(first->voxel.name() + ": bin_to_voxel's overlap is " +
                               metres(std::min(below, above)) + " but merge needs at least " +
                               metres(needed) + " (truncation + 1.87 × resolution) so that " +
                               "neighbouring voxels agree on their shared faces; raise the " +
                               "bin_to_voxel overlap or lower truncation / resolution");
        mState->ownedCubes.lo[a] = firstCubeAtOrAbove(first->ownBox.min[a], mSettings.resolution,
                                                      first->voxel.name() + "'s lower face");
        mState->ownedCubes.hi[a] = firstCubeAtOrAbove(first->ownBox.max[a], mSettings.resolution,
                                                      first->voxel.name() + "'s upper face") - 1;
    }
    const auto& only = mSettings.onlyVoxels;
    mState->isSelected =
        mMergesAll || std::find(only.begin(), only.end(), first->voxel.name()) != only.end();
    mState->allowance = std::max(kMinBlockMemory, std::min(mSettings.blockMemory,
                                                           ctx.budgetBytes() / 4));
    if (mState->isSelected) mState->hold = ctx.makeHoldBuffer();
    mState->outInfo = out;

    StreamInfo info = in;
    info.header = out;
    info.memberNames.clear();
    info.memberHeaders.clear();
    return info;
}

std::size_t Merge::workingBytes(const Chunk& in) const {
    (void)in;
    return 0;  // the chunk itself moves into the hold buffer, which accounts for it
}

std::size_t Merge::closeWorkingBytes() const {
    return mState->isSelected ? mState->allowance : 0;
}

void Merge::process(const Chunk& in, Emitter& out) {
    (void)out;
    if (!mState->isSelected) return;
    const auto points = in.as<VoxelShard>().ownPoints();
    mState->points += points.size();
    for (const ShardPoint& p : points)
        if (p.nx == 0 && p.ny == 0 && p.nz == 0) ++mState->withoutNormal;
    mState->hold->push(in.payload);
}

namespace {

// A point seen this close to edge-on still counts a little: the angle factor's floor.
constexpr double kMinCosine = 0.05;

void integrateShard(TsdfVolume& volume, const VoxelShard& shard, const MergeSettings& s) {
    const std::array<double, 3>& origin = shard.info().scan->scanner;
    for (const ShardPoint& p : shard.ownPoints()) {
        if (p.nx == 0 && p.ny == 0 && p.nz == 0) continue;
        std::array<double, 3> n{p.nx / 32767.0, p.ny / 32767.0, p.nz / 32767.0};
        const double length = std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
        for (double& c : n) c /= length;
        const double dx = p.x - origin[0], dy = p.y - origin[1], dz = p.z - origin[2];
        const double range = std::sqrt(dx * dx + dy * dy + dz * dz);
        if (!(range > 0)) continue;
        double weight = 1.0;
        if (s.rangeWeighting && range > s.referenceRange)
            weight = (s.referenceRange / range) * (s.referenceRange / range);
        if (s.angleWeighting)
            weight *= std::max(kMinCosine, -(n[0] * dx + n[1] * dy + n[2] * dz) / range);
        volume.integrate({p.x, p.y, p.z}, origin, static_cast<float>(weight),
                         s.pointToPlane ? &n : nullptr);
    }
}

} // namespace

void Merge::close(Emitter& out) {
    State& st = *mState;
    if (!st.isSelected || st.hold->size() == 0) return;
    TsdfSettings tsdf;
    tsdf.resolution = mSettings.resolution;
    tsdf.truncation = mSettings.truncation;
    IsoSurfaceExtractor extractor(mSettings.resolution, static_cast<float>(mSettings.minWeight),
                                  st.ownedCubes, kFacesPerPiece);
    if (mSettings.hasExcluded)
        extractor.skipCubes(cubesMeetingBox(mSettings.excluded, mSettings.resolution));
    // The extractor also cuts a piece where a slab ends; joining those parts again makes the
    // chunks, not only the file bytes, independent of how the voxel was split.
    std::optional<SurfacePiece> pending;
    std::uint64_t facesSent = 0;
    auto send = [&] {
        facesSent += pending->faces.size();
        out.emit(std::make_shared<MeshPiece>(st.outInfo, pending->firstVertex,
                                             std::move(pending->vertices),
                                             std::move(pending->faces), std::move(pending->seams)));
        pending.reset();
    };
    auto emitPiece = [&](SurfacePiece&& piece) {
        if (!pending) {
            pending = std::move(piece);
        } else {
            const auto offset = static_cast<std::uint32_t>(pending->vertices.size());
            for (SeamVertex seam : piece.seams) {
                seam.vertex += offset;
                pending->seams.push_back(seam);
            }
            pending->vertices.insert(pending->vertices.end(), piece.vertices.begin(),
                                     piece.vertices.end());
            pending->faces.insert(pending->faces.end(), piece.faces.begin(), piece.faces.end());
        }
        if ((facesSent + pending->faces.size()) % kFacesPerPiece == 0) send();
    };
    // Slabs of cube layers [z0, z1], in z order, halved until each one's TSDF fits.
    auto mergeSlab = [&](auto& self, std::int32_t z0, std::int32_t z1) -> void {
        LatticeBox region = st.ownedCubes;
        region.lo[2] = z0;
        region.hi = {st.ownedCubes.hi[0] + 1, st.ownedCubes.hi[1] + 1, z1 + 1};
        TsdfVolume volume(tsdf, region);
        const auto bytesNeeded = [&] {
            return volume.memoryBytes() + volume.touchedSamples() * kExtractBytesPerSample;
        };
        bool fits = true;
        // Every slab reads the held shards in place: a spilled shard is read again, never
        // written again, and a slab that turns out too large stops reading.
        const std::size_t chunks = st.hold->size();
        for (std::size_t k = 0; k < chunks && fits; ++k) {
            const PayloadPtr payload = st.hold->read(k);
            integrateShard(volume, static_cast<const VoxelShard&>(*payload), mSettings);
            if (bytesNeeded() > st.allowance && z1 > z0) {
                fits = false;
                volume = TsdfVolume(tsdf, LatticeBox{});
            }
        }
        if (!fits) {
            const std::int32_t mid = z0 + (z1 - z0) / 2;
            self(self, z0, mid);
            self(self, mid + 1, z1);
            return;
        }
        if (bytesNeeded() > st.allowance) st.overBudgetLayers += 1;
        st.slabs += 1;
        extractor.extract(volume, z0, z1, emitPiece);
    };
    mergeSlab(mergeSlab, st.ownedCubes.lo[2], st.ownedCubes.hi[2]);
    if (pending) send();
    out.count("input_points", st.points);
    out.count("slabs", st.slabs);
    out.count("points_without_normal", st.withoutNormal);
    out.count("faces", extractor.faceCount());
    if (st.overBudgetLayers > 0) out.count("layers_over_block_memory", st.overBudgetLayers);
    st.hold.reset();
}

} // namespace rf
