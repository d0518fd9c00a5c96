/// @file
/// @brief Readers for MeshAlign .aln files and pre-alignment translation files (seed §3.3.3).
#include "operators/formats/aln_format.h"

#include "engine/errors.h"

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <map>
#include <optional>
#include <sstream>
#include <stdexcept>

namespace rf {

namespace {

constexpr std::string_view kBlank = " \t\r";

struct Line {
    int number = 0;        // 1-based
    std::string_view text; // trimmed, never empty
};

// Hands out the non-blank lines of a text, trimmed, with their 1-based numbers.
class LineReader {
public:
    explicit LineReader(std::string_view text) : mText(text) {}

    std::optional<Line> next() {
        while (mPos < mText.size()) {
            const std::size_t end = std::min(mText.find('\n', mPos), mText.size());
            std::string_view text = mText.substr(mPos, end - mPos);
            mPos = end + 1;
            ++mLastLine;
            const std::size_t first = text.find_first_not_of(kBlank);
            if (first == std::string_view::npos) continue;
            text = text.substr(first, text.find_last_not_of(kBlank) - first + 1);
            return Line{mLastLine, text};
        }
        return std::nullopt;
    }

    /// Where "end of file" is reported: the line after the last one.
    int endLine() const { return mLastLine + 1; }

private:
    std::string_view mText;
    std::size_t mPos = 0;
    int mLastLine = 0;
};

std::vector<std::string_view> splitFields(std::string_view text) {
    std::vector<std::string_view> fields;
    std::size_t pos = 0;
    while ((pos = text.find_first_not_of(kBlank, pos)) != std::string_view::npos) {
        const std::size_t end = std::min(text.find_first_of(kBlank, pos), text.size());
        fields.push_back(text.substr(pos, end - pos));
        pos = end;
    }
    return fields;
}

enum class NumberStatus { Ok, NotANumber, NotFinite, OutOfRange };

NumberStatus parseNumber(std::string_view token, double& value) {
    if (token.size() > 1 && token[0] == '+' && token[1] != '-' && token[1] != '+')
        token.remove_prefix(1);
    const char* end = token.data() + token.size();
    const auto [ptr, ec] = std::from_chars(token.data(), end, value, std::chars_format::general);
    if (token.empty() || ptr != end || ec == std::errc::invalid_argument)
        return NumberStatus::NotANumber;
    if (ec == std::errc::result_out_of_range) return NumberStatus::OutOfRange;
    return std::isfinite(value) ? NumberStatus::Ok : NumberStatus::NotFinite;
}

// For a status other than Ok and NotANumber, whose wording depends on the caller.
std::string numberProblem(NumberStatus status, const std::string& quotedToken) {
    return quotedToken + (status == NumberStatus::NotFinite ? " is not a finite number"
                                                            : " is out of the range of a double");
}

// Keeps messages one line long when a line is garbage (a binary file given by mistake).
std::string inQuotes(std::string_view text) {
    constexpr std::size_t kMax = 60;
    if (text.size() <= kMax) return "'" + std::string(text) + "'";
    return "'" + std::string(text.substr(0, kMax - 3)) + "...'";
}

// Alignment files are a few KiB; the cap stops a range image given by mistake from being read
// into memory whole on a small machine.
constexpr std::uintmax_t kMaxFileBytes = 64u << 20;

std::string readWholeFile(const std::filesystem::path& path) {
    std::ifstream in(path, std::ios::binary);
    if (!in)
        throw InputError(path.string(), 0, std::string("cannot open: ") + std::strerror(errno));
    std::error_code ec;
    if (!std::filesystem::is_regular_file(path, ec))
        throw InputError(path.string(), 0, "not a regular file");
    const std::uintmax_t size = std::filesystem::file_size(path, ec);
    if (!ec && size > kMaxFileBytes)
        throw InputError(path.string(), 0,
                         "is " + std::to_string(size) +
                             " bytes, too large for an alignment file (text, at most 64 MiB); "
                             "is it the right file?");
    std::ostringstream text;
    text << in.rdbuf();
    if (in.bad()) throw InputError(path.string(), 0, "cannot read");
    return text.str();
}

class AlnParser {
public:
    AlnParser(std::string_view text, const std::string& file) : mLines(text), mFile(file) {}

    std::vector<AlignmentEntry> parse() {
        const std::optional<Line> countLine = mLines.next();
        if (!countLine)
            fail(mLines.endLine(),
                 "expected the mesh count (a whole number >= 1), got end of file");
        const int count = parseCount(*countLine);

        std::vector<AlignmentEntry> entries;
        std::map<std::string, std::size_t> indexOf;
        for (int m = 0; m < count; ++m) {
            const std::string which =
                "mesh " + std::to_string(m + 1) + " of " + std::to_string(count);
            const std::optional<Line> meshLine = mLines.next();
            if (!meshLine)
                fail(mLines.endLine(), "expected the file name of " + which + ", got end of file");
            checkMeshLine(*meshLine, which, m, count, countLine->number,
                          m == 0 ? nullptr : &entries.back());

            AlignmentEntry entry;
            entry.written = std::string(meshLine->text);
            entry.name = alnMeshName(meshLine->text);
            entry.line = meshLine->number;
            if (entry.name.empty())
                fail(entry.line, "mesh line " + inQuotes(entry.written) +
                                     " has no file name (it ends in a directory separator)");
            if (auto seen = indexOf.find(entry.name); seen != indexOf.end())
                fail(entry.line, "mesh " + inQuotes(entry.written) + " has the name '" +
                                     entry.name + "' of mesh " +
                                     inQuotes(entries[seen->second].written) + " on line " +
                                     std::to_string(entries[seen->second].line) +
                                     "; a scan may appear only once");

            const std::string mesh = "mesh " + inQuotes(entry.written);
            const std::optional<Line> comment = mLines.next();
            if (!comment || comment->text[0] != '#')
                fail(comment ? comment->number : mLines.endLine(),
                     mesh + ": expected a line starting with '#' after the file name, got " +
                         (comment ? inQuotes(comment->text) : "end of file"));
            for (int r = 0; r < 4; ++r) {
                const std::optional<Line> row = mLines.next();
                if (!row)
                    fail(mLines.endLine(), mesh + ": expected matrix row " + std::to_string(r + 1) +
                                               " of 4, got end of file");
                if (r == 0) entry.matrixLine = row->number;
                parseRow(*row, mesh + ": matrix row " + std::to_string(r + 1),
                         entry.matrix.data() + 4 * r);
            }
            indexOf.emplace(entry.name, entries.size());
            entries.push_back(std::move(entry));
        }

        const std::string after = "after mesh " + std::to_string(count) + " of " +
                                  std::to_string(count) + " (the count on line " +
                                  std::to_string(countLine->number) + ")";
        const std::optional<Line> endMarker = mLines.next();
        if (!endMarker)
            fail(mLines.endLine(), "expected the end marker '0' " + after + ", got end of file");
        if (endMarker->text != "0")
            fail(endMarker->number, "expected the end marker '0' " + after + ", got " +
                                        inQuotes(endMarker->text) + " (is the count too small?)");
        if (const std::optional<Line> extra = mLines.next())
            fail(extra->number, "unexpected text after the end marker '0' on line " +
                                    std::to_string(endMarker->number) + ": " +
                                    inQuotes(extra->text));
        return entries;
    }

private:
    [[noreturn]] void fail(int line, const std::string& message) const {
        throw InputError::atLine(mFile, line, message);
    }

    int parseCount(const Line& line) const {
        int count = 0;
        const char* end = line.text.data() + line.text.size();
        const auto [ptr, ec] = std::from_chars(line.text.data(), end, count);
        if (ec != std::errc() || ptr != end || count < 1)
            fail(line.number,
                 "expected the mesh count (a whole number >= 1), got " + inQuotes(line.text));
        return count;
    }

    // A mesh line cannot be told from other lines by its syntax alone; these are the mistakes a
    // misplaced line makes likely (a wrong count, a fifth matrix row, a deleted name).
    void checkMeshLine(const Line& line, const std::string& which, int meshesSoFar, int count,
                       int countLineNumber, const AlignmentEntry* previous) const {
        if (line.text == "0")
            fail(line.number, "found the end marker '0' after " + std::to_string(meshesSoFar) +
                                  " mesh" + (meshesSoFar == 1 ? "" : "es") +
                                  ", but the count on line " + std::to_string(countLineNumber) +
                                  " says " + std::to_string(count));
        if (line.text[0] == '#')
            fail(line.number, "expected the file name of " + which + ", got the '#' line " +
                                  inQuotes(line.text));
        const std::vector<std::string_view> fields = splitFields(line.text);
        double ignored = 0;
        bool allNumbers = fields.size() > 1;
        for (std::string_view f : fields)
            allNumbers = allNumbers && parseNumber(f, ignored) != NumberStatus::NotANumber;
        if (allNumbers)
            fail(line.number, "expected the file name of " + which + ", got a row of numbers " +
                                  inQuotes(line.text) +
                                  (previous ? " (does mesh " + inQuotes(previous->written) +
                                                  " have more than 4 matrix rows?)"
                                            : ""));
    }

    void parseRow(const Line& line, const std::string& what, double* row) const {
        const std::vector<std::string_view> fields = splitFields(line.text);
        std::vector<double> values(fields.size());
        for (std::size_t k = 0; k < fields.size(); ++k) {
            const NumberStatus status = parseNumber(fields[k], values[k]);
            if (status == NumberStatus::NotANumber)
                fail(line.number, what + ": expected 4 numbers, got " + inQuotes(line.text));
            if (status != NumberStatus::Ok)
                fail(line.number, what + ": " + numberProblem(status, inQuotes(fields[k])));
        }
        if (fields.size() != 4)
            fail(line.number, what + ": expected 4 numbers, got " + std::to_string(fields.size()) +
                                  ": " + inQuotes(line.text));
        std::copy(values.begin(), values.end(), row);
    }

    LineReader mLines;
    const std::string& mFile;
};

} // namespace

std::string alnMeshName(std::string_view meshLine) {
    const std::size_t slash = meshLine.find_last_of("/\\");
    std::string_view base = slash == std::string_view::npos ? meshLine : meshLine.substr(slash + 1);
    // As std::filesystem::path::stem: a leading dot starts a name, not an extension.
    const std::size_t dot = base.rfind('.');
    if (dot != std::string_view::npos && dot > 0) base = base.substr(0, dot);
    return std::string(base);
}

std::string formatAln(const std::vector<AlignmentEntry>& entries) {
    if (entries.empty()) throw std::invalid_argument("formatAln: an .aln file needs a mesh");
    // fgets into 1024 bytes must reach the line break, or VCG's parser reads the rest as a line.
    constexpr std::size_t kMostMeshLineBytes = 1022;
    std::string text = std::to_string(entries.size()) + "\n";
    for (const AlignmentEntry& entry : entries) {
        const std::string& mesh = entry.written;
        const auto refuse = [&mesh](const std::string& why) {
            throw std::invalid_argument("formatAln: mesh line " + inQuotes(mesh) + " " + why);
        };
        if (mesh.empty()) refuse("is empty");
        if (mesh.size() > kMostMeshLineBytes)
            refuse("is " + std::to_string(mesh.size()) + " bytes, more than the " +
                   std::to_string(kMostMeshLineBytes) + " MeshLab's parser reads");
        if (mesh.find_first_of("\n\r") != std::string::npos) refuse("holds a line break");
        if (kBlank.find(mesh.front()) != std::string_view::npos ||
            kBlank.find(mesh.back()) != std::string_view::npos)
            refuse("starts or ends with a blank, which readers drop");
        text += mesh + "\n#\n";
        for (std::size_t r = 0; r < 4; ++r) {
            for (std::size_t c = 0; c < 4; ++c) {
                // -0 reads back as 0, and == holds; "0" is what MeshLab writes for it too.
                const double v = entry.matrix[4 * r + c] == 0 ? 0.0 : entry.matrix[4 * r + c];
                if (!std::isfinite(v)) refuse("has a matrix entry that is not finite");
                char number[32];
                std::snprintf(number, sizeof number, "%.17g", v);
                text += (c ? " " : "") + std::string(number);
            }
            text += "\n";
        }
    }
    text += "0\n";
    // The rest of the rules are the reader's: what it refuses, the writer must not write.
    std::vector<AlignmentEntry> back;
    try {
        back = parseAln(text, "formatAln");
    } catch (const InputError& e) {
        throw std::invalid_argument(std::string("formatAln: would write an .aln that cannot be "
                                                "read back: ") + e.what());
    }
    for (std::size_t k = 0; k < entries.size(); ++k)
        if (back[k].matrix != entries[k].matrix)
            throw std::logic_error("formatAln: mesh " + inQuotes(entries[k].written) +
                                   ": the matrix does not read back bit for bit");
    return text;
}

std::vector<AlignmentEntry> parseAln(std::string_view text, const std::string& file) {
    return AlnParser(text, file).parse();
}

std::vector<AlignmentEntry> readAln(const std::filesystem::path& path) {
    return parseAln(readWholeFile(path), path.string());
}

std::vector<AlignmentEntry> parseTranslations(std::string_view text, const std::string& file) {
    const auto fail = [&file](int line, const std::string& message) {
        throw InputError::atLine(file, line, message);
    };
    static constexpr const char* kAxes[] = {"tx", "ty", "tz"};
    static constexpr std::string_view kShape = "'<scan name> <tx> <ty> <tz>'";

    LineReader lines(text);
    std::vector<AlignmentEntry> entries;
    std::map<std::string, int, std::less<>> lineOf;
    while (const std::optional<Line> line = lines.next()) {
        if (line->text[0] == '#') continue;
        const std::vector<std::string_view> fields = splitFields(line->text);
        if (fields.size() != 4) {
            const std::size_t values = fields.size() - 1;
            bool hasComment = false;
            for (std::string_view f : fields) hasComment = hasComment || f[0] == '#';
            std::string hint;
            if (hasComment)
                hint = " (a '#' comment must be a line of its own)";
            else if (values == 9 || values == 12 || values == 16)
                hint =
                    "; only a translation is accepted: the scanner does not rotate within a "
                    "pre-aligned sequence (seed §3.3.3), so a rotation belongs in an .aln file";
            fail(line->number, "expected " + std::string(kShape) + ", got " +
                                   std::to_string(values) + " value" + (values == 1 ? "" : "s") +
                                   " after the name " + inQuotes(fields[0]) + hint);
        }
        AlignmentEntry entry;
        entry.name = std::string(fields[0]);
        entry.written = entry.name;
        entry.line = entry.matrixLine = line->number;
        for (std::size_t axis = 0; axis < 3; ++axis) {
            const std::string_view field = fields[axis + 1];
            double& value = entry.matrix[4 * axis + 3];
            const NumberStatus status = parseNumber(field, value);
            if (status == NumberStatus::NotANumber)
                fail(line->number, "scan " + inQuotes(entry.name) + ": " + kAxes[axis] +
                                       " must be a number, got " + inQuotes(field));
            if (status != NumberStatus::Ok)
                fail(line->number, "scan " + inQuotes(entry.name) + ": " + kAxes[axis] + " " +
                                       numberProblem(status, inQuotes(field)));
        }
        if (auto seen = lineOf.find(entry.name); seen != lineOf.end())
            fail(line->number, "scan " + inQuotes(entry.name) + " is listed twice (first on line " +
                                   std::to_string(seen->second) + ")");
        lineOf.emplace(entry.name, entry.line);
        entries.push_back(std::move(entry));
    }
    if (entries.empty())
        fail(lines.endLine(), "no translations: expected lines " + std::string(kShape));
    return entries;
}

std::vector<AlignmentEntry> readTranslations(const std::filesystem::path& path) {
    return parseTranslations(readWholeFile(path), path.string());
}

} // namespace rf
