/// @file
/// @brief Test surfaces split between voxels, as merge would leave them: a grid of quads over a
/// parametric surface, each quad in one voxel, the vertices two voxels share carrying the same
/// seam key in both, and the welded union of what an operator sends back.
#pragma once

#include "operators/mesh/hole_filling.h"
#include "operators/mesh/mesh_piece.h"

#include <Eigen/Core>

#include <array>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <vector>

namespace rf::test {

/// One voxel's part: its mesh (vertices in order of grid id) and a seam key per vertex (0 for
/// vertices no other voxel has).
struct VoxelPart {
    TriangleMesh mesh;
    std::vector<std::uint64_t> seamKeys;
};

/// An nu × nv grid of quads over point(i, j); quad (i, j) goes to voxel voxelOf(i, j) (0 ..
/// voxels − 1) or nowhere when isHole(i, j). A vertex where quads of two voxels meet (holes or
/// not: it is on their face) is a seam vertex with key 1 + its grid id in every voxel that has it.
std::vector<VoxelPart> splitSurface(int nu, int nv, int voxels,
                                    const std::function<Eigen::Vector3d(int, int)>& point,
                                    const std::function<bool(int, int)>& isHole,
                                    const std::function<int(int, int)>& voxelOf);

/// One voxel's part as a single merged mesh piece.
std::shared_ptr<const MeshPiece> pieceOf(const VoxelPart& part,
                                         std::shared_ptr<const VoxelInfo> info);

/// The union of voxel meshes welded by seam key (vertices without a key stay apart), as stitch
/// welds them; `voxels[v]` holds voxel v's pieces in order.
TriangleMesh weldBySeamKeys(const std::vector<std::vector<std::shared_ptr<const MeshPiece>>>& voxels);

/// Boundary half-edges (no twin, used once) of a mesh, and whether every directed edge is used
/// at most once (a consistently oriented manifold).
std::size_t boundaryEdgeCount(const TriangleMesh& mesh);
bool isOrientedManifold(const TriangleMesh& mesh);

} // namespace rf::test
