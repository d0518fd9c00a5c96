#include "operators/mesh/iso_surface.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <tuple>

namespace rf {

namespace {

constexpr std::int64_t kKeyBias = std::int64_t{1} << 19;
constexpr std::uint64_t kKeyMask = (std::uint64_t{1} << 20) - 1;

std::string indexText(const LatticeIndex& index)
{
    return "(" + std::to_string(index[0]) + ", " + std::to_string(index[1]) + ", " +
           std::to_string(index[2]) + ")";
}

/// One Kuhn tetrahedron: a monotone corner path 0 → e_a → e_a + e_b → (1,1,1), as corner
/// offset bits (x = 1, y = 2, z = 4), and the sign of its determinant.
struct KuhnTet {
    std::array<int, 4> corner;
    int orientation;
};

constexpr int determinantSign(const std::array<int, 4>& corner)
{
    std::array<std::array<int, 3>, 3> m{};
    for (int row = 0; row < 3; ++row) {
        for (int axis = 0; axis < 3; ++axis) {
            m[static_cast<std::size_t>(row)][static_cast<std::size_t>(axis)] =
                ((corner[static_cast<std::size_t>(row + 1)] >> axis) & 1) - ((corner[0] >> axis) & 1);
        }
    }
    const int det = m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) -
                    m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0]) +
                    m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
    return det > 0 ? 1 : -1;
}

constexpr std::array<KuhnTet, 6> makeKuhnTets()
{
    constexpr std::array<std::array<int, 3>, 6> axisOrders{
        {{0, 1, 2}, {0, 2, 1}, {1, 0, 2}, {1, 2, 0}, {2, 0, 1}, {2, 1, 0}}};
    std::array<KuhnTet, 6> tets{};
    for (std::size_t t = 0; t < 6; ++t) {
        const int first = 1 << axisOrders[t][0];
        const int second = first | (1 << axisOrders[t][1]);
        tets[t].corner = {0, first, second, 7};
        tets[t].orientation = determinantSign(tets[t].corner);
    }
    return tets;
}

constexpr std::array<KuhnTet, 6> kKuhnTets = makeKuhnTets();

/// Parity of the permutation (p0, p1, p2, p3) of (0, 1, 2, 3): +1 even, −1 odd.
int permutationSign(const std::array<int, 4>& p)
{
    int inversions = 0;
    for (std::size_t a = 0; a < 4; ++a) {
        for (std::size_t b = a + 1; b < 4; ++b) {
            inversions += p[a] > p[b] ? 1 : 0;
        }
    }
    return inversions % 2 == 0 ? 1 : -1;
}

} // namespace

std::uint64_t latticeEdgeKey(const LatticeIndex& a, int direction)
{
    if (direction < 1 || direction > 7) {
        throw std::invalid_argument("lattice edge key: direction " + std::to_string(direction) +
                                    " is invalid: valid is 1..7 (bits x = 1, y = 2, z = 4)");
    }
    std::uint64_t key = static_cast<std::uint64_t>(direction);
    for (int axis = 0; axis < 3; ++axis) {
        const std::int64_t biased = std::int64_t{a[static_cast<std::size_t>(axis)]} + kKeyBias;
        if (biased < 0 || biased > static_cast<std::int64_t>(kKeyMask)) {
            throw std::invalid_argument("lattice edge key: lower endpoint " + indexText(a) +
                                        " is out of range: valid coordinates are -524288..524287");
        }
        key |= static_cast<std::uint64_t>(biased) << (3 + 20 * axis);
    }
    return key;
}

void decodeLatticeEdgeKey(std::uint64_t key, LatticeIndex& a, int& direction)
{
    direction = static_cast<int>(key & 7u);
    for (int axis = 0; axis < 3; ++axis) {
        const auto biased = static_cast<std::int64_t>((key >> (3 + 20 * axis)) & kKeyMask);
        a[static_cast<std::size_t>(axis)] = static_cast<std::int32_t>(biased - kKeyBias);
    }
}

IsoSurfaceExtractor::IsoSurfaceExtractor(double resolution, float minWeight,
                                         const LatticeBox& ownedCubes, std::size_t maxFacesPerPiece)
    : mResolution(resolution), mMinWeight(minWeight), mOwned(ownedCubes), mMaxFaces(maxFacesPerPiece)
{
    if (!std::isfinite(resolution) || !(resolution > 0.0)) {
        throw std::invalid_argument("iso surface: resolution " + std::to_string(resolution) +
                                    " m is invalid: valid is a finite value > 0");
    }
    if (std::isnan(minWeight)) {
        throw std::invalid_argument("iso surface: minimum weight is NaN: valid is any number");
    }
    if (ownedCubes.isEmpty()) {
        throw std::invalid_argument("iso surface: owned cube box " + indexText(ownedCubes.lo) +
                                    ".." + indexText(ownedCubes.hi) +
                                    " is empty: valid is lo <= hi on every axis");
    }
    for (std::size_t axis = 0; axis < 3; ++axis) {
        if (ownedCubes.lo[axis] < -kKeyBias || ownedCubes.hi[axis] > kKeyBias - 2) {
            throw std::invalid_argument("iso surface: owned cube box " + indexText(ownedCubes.lo) +
                                        ".." + indexText(ownedCubes.hi) +
                                        " is out of range: valid coordinates are -524288..524286");
        }
    }
    if (maxFacesPerPiece == 0) {
        throw std::invalid_argument("iso surface: maxFacesPerPiece is 0: valid is >= 1");
    }
}

std::uint64_t IsoSurfaceExtractor::vertexCount() const
{
    return mVertexCount;
}

std::uint64_t IsoSurfaceExtractor::faceCount() const
{
    return mFaceCount;
}

void IsoSurfaceExtractor::extract(const TsdfVolume& volume, std::int32_t zFirst, std::int32_t zLast,
                                  const std::function<void(SurfacePiece&&)>& sink)
{
    if (zFirst > zLast) {
        throw std::invalid_argument("iso surface: z range " + std::to_string(zFirst) + ".." +
                                    std::to_string(zLast) + " is empty: valid is zFirst <= zLast");
    }
    if (mStarted && zFirst != mNextZ) {
        throw std::invalid_argument("iso surface: z range starts at " + std::to_string(zFirst) +
                                    " but the previous call ended at " + std::to_string(mNextZ - 1) +
                                    ": valid is the next z, " + std::to_string(mNextZ));
    }
    if (volume.settings().resolution != mResolution) {
        throw std::invalid_argument("iso surface: volume resolution " +
                                    std::to_string(volume.settings().resolution) +
                                    " m differs from the extractor's " + std::to_string(mResolution) +
                                    " m: valid is the same lattice");
    }
    const std::int32_t zLow = std::max(zFirst, mOwned.lo[2]);
    const std::int32_t zHigh = std::min(zLast, mOwned.hi[2]);
    if (zLow <= zHigh) {
        const LatticeBox needed{{mOwned.lo[0], mOwned.lo[1], zLow},
                                {mOwned.hi[0] + 1, mOwned.hi[1] + 1, zHigh + 1}};
        const LatticeBox& region = volume.region();
        if (!region.contains(needed.lo) || !region.contains(needed.hi)) {
            throw std::invalid_argument("iso surface: volume region " + indexText(region.lo) + ".." +
                                        indexText(region.hi) + " misses corner samples of cubes " +
                                        indexText(needed.lo) + ".." + indexText(needed.hi) +
                                        ": valid is a region holding them all");
        }
    }
    mStarted = true;
    mNextZ = zLast + 1;
    if (zLow > zHigh) {
        return;
    }

    // A usable cube has its min corner touched, so the touched samples enumerate every
    // candidate; keeping only cubes with a sign change keeps this list near the surface size.
    struct SurfaceCube {
        LatticeIndex cube;
        CubeCorners corners;
    };
    std::vector<SurfaceCube> cubes;
    const LatticeBox slab{{mOwned.lo[0], mOwned.lo[1], zLow}, {mOwned.hi[0], mOwned.hi[1], zHigh}};
    volume.forEachTouched([&](const LatticeIndex& minCorner) {
        if (!slab.contains(minCorner) || mSkipped.contains(minCorner)) {
            return;
        }
        SurfaceCube candidate{minCorner, {}};
        bool anyInside = false;
        bool anyOutside = false;
        for (int corner = 0; corner < 8; ++corner) {
            const LatticeIndex index{minCorner[0] + (corner & 1), minCorner[1] + ((corner >> 1) & 1),
                                     minCorner[2] + ((corner >> 2) & 1)};
            float weight = 0.0f;
            float& tsdf = candidate.corners.tsdf[static_cast<std::size_t>(corner)];
            if (!volume.sample(index, tsdf, weight) || !(weight >= mMinWeight)) {
                return;
            }
            (tsdf < 0.0f ? anyInside : anyOutside) = true;
        }
        if (anyInside && anyOutside) {
            cubes.push_back(candidate);
        }
    });
    std::sort(cubes.begin(), cubes.end(), [](const SurfaceCube& x, const SurfaceCube& y) {
        return std::tie(x.cube[2], x.cube[1], x.cube[0]) < std::tie(y.cube[2], y.cube[1], y.cube[0]);
    });
    for (const SurfaceCube& surfaceCube : cubes) {
        advanceToLayer(surfaceCube.cube[2]);
        extractCube(surfaceCube.cube, surfaceCube.corners, sink);
    }
    flush(sink);
}

void IsoSurfaceExtractor::advanceToLayer(std::int32_t z)
{
    if (z == mLayerZ) {
        return;
    }
    if (z == mLayerZ + 1) {
        std::swap(mEdgeVertices[0], mEdgeVertices[1]);
        mEdgeVertices[1].clear();
    } else {
        mEdgeVertices[0].clear();
        mEdgeVertices[1].clear();
    }
    mLayerZ = z;
}

bool IsoSurfaceExtractor::isSeam(const LatticeIndex& a, int direction) const
{
    for (std::size_t axis = 0; axis < 3; ++axis) {
        if ((direction >> axis & 1) == 0 && (a[axis] == mOwned.lo[axis] || a[axis] == mOwned.hi[axis] + 1)) {
            return true;
        }
    }
    return false;
}

std::uint32_t IsoSurfaceExtractor::edgeVertex(const LatticeIndex& cube, int lowerCorner,
                                              int upperCorner, const CubeCorners& corners)
{
    const LatticeIndex a{cube[0] + (lowerCorner & 1), cube[1] + ((lowerCorner >> 1) & 1),
                         cube[2] + ((lowerCorner >> 2) & 1)};
    const int direction = upperCorner ^ lowerCorner;
    const std::uint64_t key = latticeEdgeKey(a, direction);
    auto& layer = mEdgeVertices[static_cast<std::size_t>(a[2] - mLayerZ)];
    if (const auto found = layer.find(key); found != layer.end()) {
        return found->second;
    }
    if (mVertexCount > std::numeric_limits<std::uint32_t>::max()) {
        throw std::length_error("iso surface: more than 2^32 vertices in one voxel: valid is fewer "
                                "(use smaller voxels or a coarser resolution)");
    }
    const auto fa = static_cast<double>(corners.tsdf[static_cast<std::size_t>(lowerCorner)]);
    const auto fb = static_cast<double>(corners.tsdf[static_cast<std::size_t>(upperCorner)]);
    const double t = std::clamp(fa / (fa - fb), 0.01, 0.99);
    std::array<float, 3> position{};
    for (std::size_t axis = 0; axis < 3; ++axis) {
        const double from = static_cast<double>(a[axis]) * mResolution;
        const double to = static_cast<double>(a[axis] + (direction >> axis & 1)) * mResolution;
        position[axis] = static_cast<float>(from + t * (to - from));
    }
    const auto vertex = static_cast<std::uint32_t>(mVertexCount++);
    const auto local = static_cast<std::uint32_t>(mPiece.vertices.size());
    mPiece.vertices.push_back(position);
    if (isSeam(a, direction)) {
        mPiece.seams.push_back(SeamVertex{local, key});
    }
    layer.emplace(key, vertex);
    return vertex;
}

void IsoSurfaceExtractor::addFace(std::uint32_t a, std::uint32_t b, std::uint32_t c,
                                  const std::function<void(SurfacePiece&&)>& sink)
{
    mPiece.faces.push_back({a, b, c});
    ++mFaceCount;
    if (mFaceCount % mMaxFaces == 0) {
        flush(sink);
    }
}

void IsoSurfaceExtractor::flush(const std::function<void(SurfacePiece&&)>& sink)
{
    if (!mPiece.faces.empty()) {
        sink(std::move(mPiece));
    }
    mPiece = SurfacePiece{};
    mPiece.firstVertex = mVertexCount;
}

void IsoSurfaceExtractor::extractCube(const LatticeIndex& cube, const CubeCorners& corners,
                                      const std::function<void(SurfacePiece&&)>& sink)
{
    for (const KuhnTet& tet : kKuhnTets) {
        std::array<int, 4> inside{};
        std::array<int, 4> outside{};
        int insideCount = 0;
        int outsideCount = 0;
        for (int v = 0; v < 4; ++v) {
            if (corners.tsdf[static_cast<std::size_t>(tet.corner[static_cast<std::size_t>(v)])] < 0.0f) {
                inside[static_cast<std::size_t>(insideCount++)] = v;
            } else {
                outside[static_cast<std::size_t>(outsideCount++)] = v;
            }
        }
        if (insideCount == 0 || insideCount == 4) {
            continue;
        }
        // Tet vertices are listed along a monotone path, so the lower endpoint of an edge is
        // the one with the smaller path position.
        const auto vertexOn = [&](int v, int w) {
            const int lower = tet.corner[static_cast<std::size_t>(std::min(v, w))];
            const int upper = tet.corner[static_cast<std::size_t>(std::max(v, w))];
            return edgeVertex(cube, lower, upper, corners);
        };
        if (insideCount == 1 || insideCount == 3) {
            // The cut-off corner i and the others j < k < l: for a positively oriented (i, j, k, l)
            // the triangle (ij, ik, il) faces away from i.
            const bool loneInside = insideCount == 1;
            const int i = loneInside ? inside[0] : outside[0];
            const auto& rest = loneInside ? outside : inside;
            const int j = rest[0];
            const int k = rest[1];
            const int l = rest[2];
            const bool facesAwayFromI = tet.orientation * permutationSign({i, j, k, l}) > 0;
            // Away from a lone inside corner is outwards; towards a lone outside corner too.
            const bool keepOrder = facesAwayFromI == loneInside;
            const std::uint32_t ij = vertexOn(i, j);
            const std::uint32_t second = vertexOn(i, keepOrder ? k : l);
            const std::uint32_t third = vertexOn(i, keepOrder ? l : k);
            addFace(ij, second, third, sink);
            continue;
        }
        // Inside i < j, outside k < l: for a positively oriented (i, j, k, l) the quad
        // (ik, il, jl, jk) faces the outside corners.
        const int i = inside[0];
        const int j = inside[1];
        const int k = outside[0];
        const int l = outside[1];
        const bool forward = tet.orientation * permutationSign({i, j, k, l}) > 0;
        const std::uint32_t ik = vertexOn(i, k);
        const std::uint32_t q1 = forward ? vertexOn(i, l) : vertexOn(j, k);
        const std::uint32_t jl = vertexOn(j, l);
        addFace(ik, q1, jl, sink);
        const std::uint32_t q3 = forward ? vertexOn(j, k) : vertexOn(i, l);
        addFace(ik, jl, q3, sink);
    }
}

} // namespace rf
