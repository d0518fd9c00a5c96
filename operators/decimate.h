/// @file
/// @brief `decimate` (seed §2.5.2, §3.6.3, §4.5): every merged voxel mesh simplified into levels
/// of detail, the seed's 20, 10 and 5 % of its faces by default, that weld across voxels at any
/// mix of levels without cracks.
///
/// Input: merge's voxel streams (VoxelInfo::isMerged(), no level), one mesh per voxel in pieces.
/// Output: per voxel, one sub-stream per level, named after it ("full", then "20pct", "10pct",
/// "5pct": decimateLevelName), whose header is the voxel's VoxelInfo with `level` and the level's
/// error set, and whose pieces carry the seam vertices with their keys, so write_ply writes
/// `<dir>/<level>/voxel_x_y_z.ply` and stitch welds any one level.
///
/// Method (simplifyVoxelMesh): quadric edge collapses with meshoptimizer 0.18 on the voxel's
/// welded mesh, its seam vertices and the border vertices next to them locked. Why that is
/// enough: a seam vertex lies on a voxel face, and a voxel's mesh ends at its faces (merge
/// extracts only the voxel's own cells), so every seam vertex is a border vertex and every seam
/// edge a border edge; a level keeps them all, bit for bit, and two neighbouring voxels at any two
/// levels still meet on the same polyline. The rest of the border (holes, the scanned surface's
/// edge: on merged scans a third of all edges) simplifies along itself, so that a level can reach
/// its share; a block that this leaves folded is simplified again with its whole border locked
/// (counted as border_locked_blocks). The first level, `full`, simplifies only as far as `full_error` allows: marching
/// tetrahedra make many thin triangles on flat parts, which a quarter of the lattice spacing
/// removes without a visible change (counted as full_removed_faces). Each further level is made
/// from the one before, with target ratio × the full level's faces, and stops short of it where
/// its error would pass `max_error`. Errors are meshoptimizer's estimates, summed over the passes
/// that made a level, so a level's error bounds its distance from merge's mesh, not only from
/// the level before. meshoptimizer 0.18 can fold faces or lay slivers along a locked border that
/// the neighbouring voxel could lay too; simplifyVoxelMesh refuses those where they could meet
/// their twin (flipping, or locking the vertices around them and simplifying the block again),
/// counted as flipped_edges, locked_vertices and unsimplified_blocks; simplify_passes counts the
/// meshoptimizer calls, passes run again included.
///
/// Memory: process() only holds the pieces (an accounted, spillable hold buffer); close() builds
/// the voxel's mesh and at most two levels at a time, and closeWorkingBytes() declares that
/// plus meshoptimizer's state for one call (about 236 B per vertex). A voxel with more than
/// `block_faces` faces or vertices is simplified in blocks (halves by the median face centroid,
/// recursively), each with borders locked, so one call never holds more than a block's state;
/// the blocks share their cut vertices, so the level stays welded inside the voxel.
///
/// Determinism: a level depends only on the voxel's mesh and the parameters. The blocks follow
/// `block_faces`, never the memory budget (unlike merge's slabs, a split changes where
/// simplification may collapse), so outputs are byte-identical for any budget and thread count.
#pragma once

#include "engine/operator.h"
#include "operators/mesh/simplify_voxel_mesh.h"
#include "operators/voxels/voxel_shard.h"

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace rf {

/// The name of the level at `ratio` of the full level's faces: the percentage with up to six
/// significant digits and "pct" ("20pct", "5pct", "2.5pct"), a plain folder name. The first level
/// is "full".
std::string decimateLevelName(double ratio);

class Decimate final : public Operator {
public:
    static constexpr std::string_view kFullLevel = "full";

    static OperatorSpec spec();
    /// @throw ParamError naming the parameter and its valid range: a ratio outside (0, 1],
    /// levels not strictly decreasing or with the same name, full_error above max_error.
    explicit Decimate(const Params& params);
    ~Decimate() override;

    /// @throw RuntimeError if the stream is not a merged voxel's mesh without a level.
    StreamInfo open(const StreamInfo& in, Context& ctx) override;
    /// 0: the piece moves into the hold buffer, which accounts for it.
    std::size_t workingBytes(const Chunk& in) const override;
    /// The voxel's mesh, simplifyWorkingBytes for it, one piece read back and one being built.
    std::size_t closeWorkingBytes() const override;
    /// Holds the piece. @throw std::logic_error if it does not continue the voxel's vertex ranks;
    /// RuntimeError if it is not a merged voxel's piece.
    void process(const Chunk& in, Emitter& out) override;
    /// Simplifies and emits every level. @throw RuntimeError naming the voxel if a face names a
    /// vertex that never arrived, or the mesh cannot keep its seams (simplifyVoxelMesh).
    void close(Emitter& out) override;

    const SimplifySettings& settings() const { return mSettings; }
    /// Level names in order: "full", then one per ratio.
    const std::vector<std::string>& levelNames() const { return mLevelNames; }

private:
    struct State;
    SimplifySettings mSettings;
    std::vector<std::string> mLevelNames;
    std::unique_ptr<State> mState;
};

} // namespace rf
