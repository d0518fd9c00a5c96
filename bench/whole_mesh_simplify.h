/// @file
/// @brief The baseline of the decimation comparison (issue 12): one meshopt_simplify call on the
/// whole welded mesh, nothing locked, against decimate's per-voxel levels with locked borders
/// (operators/mesh/simplify_voxel_mesh.h).
#pragma once

#include "operators/formats/ply_format.h"

#include <cstdint>

namespace rf {

/// What simplifyWholeMesh did.
struct WholeMeshSimplification {
    std::uint64_t inputVertices = 0, inputFaces = 0;
    std::uint64_t targetFaces = 0;  ///< floor(ratio × input faces), as decimate targets a block
    std::uint64_t vertices = 0, faces = 0;  ///< of the result, unused vertices removed
    /// meshopt_simplifyScale of the input: meshoptimizer's errors are relative to it, so metres =
    /// relative error × scaleM.
    double scaleM = 0;
    double errorLimitM = 0;  ///< the limit asked for (m)
    double errorM = 0;       ///< meshoptimizer's estimate of the result's error (m)
    double seconds = 0;      ///< wall time of the meshopt_simplify call alone
};

/// Simplifies `mesh` in place with one meshopt_simplify call (meshoptimizer 0.18) over all its
/// faces, no option set (so its borders may move along themselves, unlike decimate's), to
/// floor(ratio × faces) faces or as far as maxErrorM allows. The error convention is
/// simplify_voxel_mesh.cpp's: the limit in metres divided by meshopt_simplifyScale, the
/// achieved error multiplied back. The vertices are then compacted to those the faces use, in
/// order of first use; normals and confidence are dropped (the comparison is of positions).
/// Memory: meshoptimizer's state (rf::meshoptSimplifyBytes) besides the mesh; the indices are
/// simplified in place.
/// @throw RuntimeError for a ratio outside (0, 1], a negative error limit, a mesh without faces.
WholeMeshSimplification simplifyWholeMesh(PlyMesh& mesh, double ratio, double maxErrorM);

} // namespace rf
