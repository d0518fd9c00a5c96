/// @file
/// @brief `transform`: apply a rigid 4×4 matrix to every return of a scan (seed §3.3.4,
/// "multiplying every non-zero (x,y,z) value with the matrix").
#pragma once

#include "engine/operator.h"
#include "operators/formats/aln_format.h"
#include "operators/range_image/range_image.h"

#include <map>
#include <memory>
#include <string>
#include <vector>

namespace rf {

/// Maps every return pixel p to M·(p, 1), computed in double and rounded to float; no-return
/// pixels stay (0, 0, 0). M comes from exactly one source:
/// - `matrix`: one matrix for every scan (default the identity);
/// - `aln`: a MeshAlign .aln file (seed §3.3.4, "apply the matrices in the corresponding ALN
///   files"), or `translations`: a pre-alignment translation file (seed §3.3.3); see
///   operators/formats/aln_format.h for both formats and how entries match ScanInfo::name. Each
///   stream takes its scan's entry; a scan without one is an error, or passes unchanged (M = I)
///   with `missing: identity`.
/// Parallel: process() only reads members set by the constructor and open().
class Transform final : public Operator {
public:
    static OperatorSpec spec();

    /// Reads and checks the alignment file, if one is set, so a bad file fails when the graph
    /// loads (and, as the engine makes one instance per stream, once more per stream: alignment
    /// files are a few KiB). Every entry is checked, not only those of scans in this run.
    /// `matrix` is set "explicitly" when it is not the identity: Params carry defaults, so an
    /// identity written in the graph cannot be told from the default (and changes nothing).
    /// @throw ParamError("matrix", ...) unless checkRigid() accepts `matrix`, or if it is not the
    /// identity while `aln` or `translations` is set; ParamError("translations", ...) if both
    /// files are set; ParamError("missing", ...) for a value other than error / identity, or for
    /// `identity` without a file.
    /// @throw InputError "file:line: ..." for a malformed file (see readAln(), readTranslations())
    /// or a file matrix that is not rigid within kFileRigidTolerance (at its first row's line).
    explicit Transform(const Params& params);

    /// Picks the stream's matrix (see matrix()).
    /// @return the input stream with the header transformedScan(scan, matrix()).
    /// @throw RuntimeError if the stream has no ScanInfo header.
    /// @throw ParamError("aln" or "translations", ...) naming the scan, the file and the names the
    /// file has, if the scan has no entry and `missing` is `error`.
    StreamInfo open(const StreamInfo& in, Context& ctx) override;

    /// One output tile the size of the input's own rows (transformTileBytes()).
    std::size_t workingBytes(const Chunk& in) const override;

    void process(const Chunk& in, Emitter& out) override;

    /// The matrix process() applies: `matrix`; with a file, the identity until open() sets the
    /// entry of the stream's scan (or the identity for a missing scan with `missing: identity`).
    const Matrix4& matrix() const { return mMatrix; }

private:
    Matrix4 mMatrix;
    std::string mSourceParam;  ///< "aln" or "translations"; empty when `matrix` is the source
    std::string mSourceFile;   ///< the file as the parameter gives it
    std::vector<AlignmentEntry> mEntries;             ///< file order
    std::map<std::string, std::size_t> mEntryOfScan;  ///< ScanInfo::name → index in mEntries
    bool mIsMissingIdentity = false;
    std::shared_ptr<const ScanInfo> mOutScan;  ///< set by open(), shared by every output tile
};

/// Most a rigid matrix's rotation may deviate: max |(RᵀR − I)ᵢⱼ| and |det R − 1|.
inline constexpr double kRigidTolerance = 1e-6;

/// The same bound for matrices read from alignment files: MeshLab writes .aln entries with "%lf",
/// six decimals, so each entry is off by up to 5e-7, which moves |RᵀR − I| by up to ~1.8e-6 and
/// det R by up to ~2.6e-6 for a perfectly rigid motion.
inline constexpr double kFileRigidTolerance = 1e-5;

/// What keeps `m` from being a rigid motion, or "" when it is one: the last row is not exactly
/// 0 0 0 1 (the kernel applies only the affine part, so anything else would be dropped silently),
/// or the rotation R (upper-left 3×3) is not orthonormal with det +1 within `tolerance`. Worded
/// with the measured deviation, e.g. "matrix is not rigid: |R^T R - I| = 0.03 (max 1e-6)".
std::string findNonRigidity(const Matrix4& m, double tolerance = kRigidTolerance);

/// Checks that `values` is a rigid motion written row-major: 16 finite numbers that
/// findNonRigidity() accepts within kRigidTolerance.
/// @return the matrix. @throw ParamError(param, ...) saying what is wrong and the measured
/// deviation.
Matrix4 checkRigid(const std::vector<double>& values, const std::string& param);

/// A deviation as messages print it: 3 significant digits, exponent without padding ("0.012",
/// "1e-6", "0").
std::string formatDeviation(double value);

/// The product a · b of row-major 4×4 matrices (apply b first, then a).
Matrix4 matrixProduct(const Matrix4& a, const Matrix4& b);

/// A copy of `scan` after applying m to its points: scanner = M·scanner and
/// transform = M · (old transform); name and size unchanged.
std::shared_ptr<ScanInfo> transformedScan(const ScanInfo& scan, const Matrix4& m);

/// bytes() of the tile transformTile() makes from `tile`.
std::size_t transformTileBytes(const ImageTile& tile);

/// The kernel: `tile`'s own rows (halo rows are ignored) with every return mapped by m, as a tile
/// without halo that points to `outScan`. A return whose image rounds to exactly (0, 0, 0) is kept
/// there and so reads as no-return from then on (ambiguous by the pixel convention, not nudged);
/// that needs every coordinate of M·p below ~1e-45 m, i.e. a return at the origin's preimage.
/// @throw std::invalid_argument if outScan is null or its size differs from the tile's scan.
std::shared_ptr<const ImageTile> transformTile(const ImageTile& tile, const Matrix4& m,
                                               std::shared_ptr<const ScanInfo> outScan);

} // namespace rf
