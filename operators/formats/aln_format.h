/// @file
/// @brief Alignment files that give each scan a rigid motion: MeshAlign `.aln` files (seed §3.3.3,
/// the result of global registration) and pre-alignment translation files (seed §3.3.3, the
/// translations measured on site with fiducial markers).
///
/// **MeshAlign `.aln`** (as MeshLab's ALNParser reads and writes it):
/// @code
/// 3                      mesh count N >= 1
/// scans/scan_012.ply     mesh file name
/// #                      exactly one line starting with '#' (MeshLab keeps "W: quality" here)
/// 1 0 0 0.5              four rows of four numbers: the row-major 4×4 matrix, p' = M p
/// 0 1 0 0
/// 0 0 1 0
/// 0 0 0 1
/// ...                    N - 1 more meshes
/// 0                      the end marker
/// @endcode
/// A mesh line may be any text except `0`, a line starting with '#' or a row of numbers: those
/// are what a wrong count, a deleted name or a fifth matrix row look like, and are reported so.
///
/// **Translation file** (rangeflow's own format for the seed's "translations relatively to the
/// identity range image, stored as vectors in a separate file"):
/// @code
/// # sequence north: translations (m) of each scan relative to the identity scan north_00
/// north_00   0     0     0
/// north_01   4.25 -0.5   0
/// north_02   8.5  -1.25  0.02
/// @endcode
/// One scan per line: `<scan name> <tx> <ty> <tz>`, separated by spaces or tabs; the scan's
/// points map by p' = p + t into the identity scan's frame. The scanner may not rotate within a
/// pre-aligned sequence (seed §3.3.3), so a line carrying rotation numbers is rejected; the
/// identity scan itself may be listed as `0 0 0` or left out (see transform's `missing`). Lines
/// whose first non-blank character is '#' are comments; a '#' later in a line is not.
///
/// Both readers are tolerant of blank lines, CRLF line ends and spaces or tabs at either end of a
/// line, and strict about everything else. Numbers are decimal (C's strtod without hex, nan or
/// inf; a leading '+' is allowed).
///
/// **Matching entries to scans.** An entry's name is compared with ScanInfo::name exactly:
/// for `.aln`, the name is the file stem of the mesh line (directories, '/' or '\', and the last
/// extension stripped: `C:\parthenon\scan_012.pfm` → `scan_012`), so a mesh made from
/// `scan_012.pfm` matches the scan read from it; in a translation file the name is taken as
/// written.
#pragma once

#include "operators/range_image/range_image.h"

#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

namespace rf {

/// One scan's motion as an alignment file gives it.
struct AlignmentEntry {
    std::string name;    ///< matched with ScanInfo::name (see the file comment)
    std::string written; ///< as the file writes it: the .aln mesh line, or the translation name
    Matrix4 matrix = kIdentity4; ///< row-major, p' = M p; NOT checked for rigidity here
    int line = 0;                ///< 1-based line of the entry (the .aln mesh line)
    int matrixLine = 0;          ///< 1-based line of the first matrix row (translations: == line)
};

/// The name an .aln mesh line matches scans by: its file stem, e.g. "a/b\scan_012.ply" →
/// "scan_012", ".hidden" → ".hidden", "scan" → "scan". Empty for a line ending in '/' or '\'.
std::string alnMeshName(std::string_view meshLine);

/// Parses the text of an .aln file; `file` only labels errors.
/// @return the entries in file order, with unique names.
/// @throw InputError::atLine(file, line, ...) with the 1-based line of the problem (end of file
/// is the line after the last one): a count that is not a whole number >= 1, a matrix row that
/// is not exactly 4 finite numbers, a missing '#' line, fewer or more meshes than the count, a
/// missing final `0` or text after it, a mesh line without a file stem, a duplicate name.
std::vector<AlignmentEntry> parseAln(std::string_view text, const std::string& file);

/// parseAln() of the file at `path` (errors name `path` as given).
/// @throw InputError "path: offset 0: ..." if it cannot be read or is over 64 MiB (no
/// alignment file is; a range image given by mistake is not read into memory).
std::vector<AlignmentEntry> readAln(const std::filesystem::path& path);

/// The text of an .aln file giving each entry's `matrix` to its `written` mesh line (`name`,
/// `line` and `matrixLine` are not used): the count, then per entry the mesh line, a `#` line and
/// the four rows in "%.17g" (so parseAln() gives back the same doubles), then `0`. VCG's parser
/// (MeshLab, MeshAlign) reads a mesh line with fgets into 1024 bytes and everything else with
/// fscanf, which skips blank space before a line; so a mesh line must fit (at most 1022 bytes),
/// not start or end with a blank, not hold a line break, and be one parseAln() takes for a mesh
/// line (not `0`, not starting with '#', not a row of numbers, with a file stem, stems unique).
/// @throw std::invalid_argument naming the entry and the rule it breaks, or for no entries or a
/// matrix entry that is not finite.
std::string formatAln(const std::vector<AlignmentEntry>& entries);

/// Parses the text of a translation file; `file` only labels errors.
/// @return one entry per scan, in file order, each a pure translation matrix.
/// @throw InputError::atLine(file, line, ...) for a line that is not a name and 3 finite
/// numbers (with a hint when it carries a rotation), a duplicate name, or a file without entries.
std::vector<AlignmentEntry> parseTranslations(std::string_view text, const std::string& file);

/// parseTranslations() of the file at `path` (errors name `path` as given).
/// @throw InputError "path: offset 0: ..." as readAln().
std::vector<AlignmentEntry> readTranslations(const std::filesystem::path& path);

} // namespace rf
