/// @file
/// @brief Reading and writing `<image>.json` scan sidecars.
#include "operators/formats/scan_sidecar.h"

#include "engine/atomic_file.h"
#include "engine/errors.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <limits>
#include <optional>
#include <sstream>
#include <string_view>

namespace rf {

namespace {

struct TextPosition {
    int line = 1;
    int column = 1;
};

TextPosition lineAndColumn(const std::string& text, std::size_t offset) {
    TextPosition pos;
    for (std::size_t i = 0; i < offset && i < text.size(); ++i) {
        if (text[i] == '\n') {
            ++pos.line;
            pos.column = 1;
        } else {
            ++pos.column;
        }
    }
    return pos;
}

constexpr std::string_view kFormat = "rangeflow-scan";
constexpr int kVersion = 1;
constexpr std::string_view kKnownKeys[] = {"format",  "version",   "name",
                                           "width",   "height",    "scanner",
                                           "transform", "horizontal_fov_deg"};

std::string knownKeysText() {
    std::string s;
    for (std::string_view key : kKnownKeys) s += (s.empty() ? "" : ", ") + std::string(key);
    return s;
}

/// Checks one sidecar's values; messages point at the line of the key they are about (nlohmann
/// keeps no positions for values, so the key's first occurrence in the text stands in).
class SidecarChecker {
public:
    SidecarChecker(std::string file, const std::string& text)
        : mFile(std::move(file)), mText(text) {}

    [[noreturn]] void fail(std::string_view key, const std::string& message) const {
        throw InputError::atLine(mFile, lineOf(key), message);
    }

    std::string string(const nlohmann::json& value, std::string_view key) const {
        if (!value.is_string()) fail(key, "\"" + std::string(key) + "\" must be a string");
        return value.get<std::string>();
    }

    std::int64_t integer(const nlohmann::json& value, std::string_view key) const {
        if (!value.is_number_integer())
            fail(key, "\"" + std::string(key) + "\" must be a whole number, found " + value.dump());
        if (value.is_number_unsigned() &&
            value.get<std::uint64_t>() >
                static_cast<std::uint64_t>(std::numeric_limits<std::int64_t>::max()))
            fail(key, "\"" + std::string(key) + "\" is too large: " + value.dump());
        return value.get<std::int64_t>();
    }

    double number(const nlohmann::json& value, std::string_view key) const {
        if (!value.is_number())
            fail(key, "\"" + std::string(key) + "\" must be a number, found " + value.dump());
        return value.get<double>();
    }

    template <std::size_t N>
    std::array<double, N> numbers(const nlohmann::json& value, std::string_view key) const {
        const std::string expected =
            "\"" + std::string(key) + "\" must be an array of " + std::to_string(N) + " numbers";
        if (!value.is_array() || value.size() != N) fail(key, expected + ", found " + value.dump());
        std::array<double, N> out{};
        for (std::size_t i = 0; i < N; ++i) {
            if (!value[i].is_number())
                fail(key, expected + ", element " + std::to_string(i) + " is " + value[i].dump());
            out[i] = value[i].get<double>();
        }
        return out;
    }

private:
    int lineOf(std::string_view key) const {
        if (key.empty()) return 1;
        const std::size_t at = mText.find("\"" + std::string(key) + "\"");
        return at == std::string::npos ? 1 : lineAndColumn(mText, at).line;
    }

    std::string mFile;
    const std::string& mText;
};

std::string readWholeFile(const std::filesystem::path& path) {
    if (!std::filesystem::is_regular_file(path))
        throw InputError(path.string(), 0, "scan sidecar is not a regular file");
    // Checked before reading: a large file given by mistake is refused, not read into memory.
    std::error_code ec;
    if (const auto size = std::filesystem::file_size(path, ec); !ec && size > kMaxSidecarBytes)
        throw InputError(path.string(), 0, "scan sidecar is " + std::to_string(size) +
                                               " bytes; at most " +
                                               std::to_string(kMaxSidecarBytes) +
                                               " are read (a sidecar is a few hundred bytes; "
                                               "is this the right file?)");
    std::ifstream in(path, std::ios::binary);
    std::ostringstream text;
    if (in) text << in.rdbuf();
    if (!in) throw InputError(path.string(), 0, "cannot read the scan sidecar");
    return text.str();
}

nlohmann::json parseJson(const std::string& file, const std::string& text) {
    try {
        return nlohmann::json::parse(text);
    } catch (const nlohmann::json::parse_error& e) {
        // e.byte is 1-based and points at the offending character (or one past the end).
        const auto [line, column] = lineAndColumn(text, e.byte == 0 ? 0 : e.byte - 1);
        // nlohmann's text is "[json.exception.parse_error.101] parse error at line L, column C:
        // reason"; keep the reason, since the location is printed our way.
        const std::string what = e.what();
        const std::size_t colon = what.find(": ");
        const std::string reason = colon == std::string::npos ? what : what.substr(colon + 2);
        throw InputError::atLine(file, line,
                                 "column " + std::to_string(column) +
                                     ": invalid JSON in scan sidecar: " + reason);
    } catch (const nlohmann::json::out_of_range& e) {
        // A number beyond double's range ("1e999"): nlohmann names the text but not its place,
        // so the place is where that text first occurs.
        const std::string what = e.what();
        const std::size_t open = what.find("parsing '");
        const std::size_t close = what.rfind('\'');
        const std::string number = open == std::string::npos || close <= open + 9
                                       ? std::string()
                                       : what.substr(open + 9, close - open - 9);
        const std::size_t at = number.empty() ? std::string::npos : text.find(number);
        const auto [line, column] = lineAndColumn(text, at == std::string::npos ? 0 : at);
        throw InputError::atLine(file, line,
                                 "column " + std::to_string(column) +
                                     ": invalid JSON in scan sidecar: the number " +
                                     (number.empty() ? std::string("here") : "'" + number + "'") +
                                     " is beyond the range of a double (about 1.8e308)");
    }
}

std::string number(double v) { return nlohmann::json(v).dump(); }

} // namespace

std::filesystem::path sidecarPathFor(const std::filesystem::path& imagePath) {
    std::filesystem::path sidecar = imagePath;
    sidecar += ".json";
    return sidecar;
}

std::optional<std::string> scanNameProblem(std::string_view name) {
    if (name.empty()) return "must not be empty";
    if (name == "." || name == "..")
        return "must not be '.' or '..' (they name a folder, not a file)";
    if (name.size() > kMaxScanNameBytes)
        return "is " + std::to_string(name.size()) + " bytes; at most " +
               std::to_string(kMaxScanNameBytes) + " are allowed";
    for (const char c : name) {
        const auto byte = static_cast<unsigned char>(c);
        if (c == '/' || c == '\\') return "must not contain '/' or '\\' (path separators)";
        if (byte < 0x20 || byte == 0x7f)
            return "must not contain control characters (byte " + std::to_string(byte) + ")";
    }
    return std::nullopt;
}

ScanInfo readScanSidecar(const std::filesystem::path& imagePath, std::int64_t width,
                         std::int64_t height) {
    const std::filesystem::path path = sidecarPathFor(imagePath);
    std::error_code ec;
    if (!std::filesystem::exists(path, ec)) {
        ScanInfo scan;
        scan.name = imagePath.stem().string();
        scan.width = width;
        scan.height = height;
        return scan;
    }
    return parseScanSidecar(readWholeFile(path), path.string(), imagePath.stem().string(), width,
                            height);
}

ScanInfo parseScanSidecar(const std::string& text, const std::string& file,
                          const std::string& defaultName, std::int64_t width,
                          std::int64_t height) {
    ScanInfo scan;
    scan.name = defaultName;
    scan.width = width;
    scan.height = height;
    if (text.size() > kMaxSidecarBytes)
        throw InputError(file, 0, "scan sidecar is " + std::to_string(text.size()) +
                                      " bytes; at most " + std::to_string(kMaxSidecarBytes) +
                                      " are read (a sidecar is a few hundred bytes; is this "
                                      "the right file?)");
    const nlohmann::json doc = parseJson(file, text);
    const SidecarChecker check(file, text);

    if (!doc.is_object()) check.fail("", "a scan sidecar must be a JSON object");
    for (const auto& [key, value] : doc.items())
        if (std::find(std::begin(kKnownKeys), std::end(kKnownKeys), key) == std::end(kKnownKeys))
            check.fail(key, "unknown key \"" + key + "\" (known: " + knownKeysText() + ")");
    if (!doc.contains("format") || check.string(doc["format"], "format") != kFormat)
        check.fail("format", "\"format\" must be \"" + std::string(kFormat) + "\"");
    if (!doc.contains("version") || check.integer(doc["version"], "version") != kVersion)
        check.fail("version", "\"version\" must be " + std::to_string(kVersion) +
                                  " (the only sidecar version this build reads)");
    if (doc.contains("name")) {
        scan.name = check.string(doc["name"], "name");
        if (const auto problem = scanNameProblem(scan.name))
            check.fail("name", "\"name\" " + *problem + ", found " +
                                   nlohmann::json(scan.name).dump() +
                                   "; scan names become output file and folder names "
                                   "(dir: out/{scan}), so rename the scan in this sidecar");
    }
    for (const auto& [key, expected] : {std::pair{"width", width}, std::pair{"height", height}}) {
        if (!doc.contains(key)) continue;
        const std::int64_t given = check.integer(doc[key], key);
        if (given != expected)
            check.fail(key, "\"" + std::string(key) + "\" is " + std::to_string(given) +
                                " but the image is " + std::to_string(width) + "x" +
                                std::to_string(height) +
                                " (the sidecar belongs to another image?)");
    }
    if (doc.contains("scanner")) scan.scanner = check.numbers<3>(doc["scanner"], "scanner");
    if (doc.contains("transform"))
        scan.transform = check.numbers<16>(doc["transform"], "transform");
    if (doc.contains("horizontal_fov_deg")) {
        const double fov = check.number(doc["horizontal_fov_deg"], "horizontal_fov_deg");
        if (!(fov > 0 && fov <= 360))
            check.fail("horizontal_fov_deg",
                       "\"horizontal_fov_deg\" must be more than 0 and at most 360 degrees (360 "
                       "for a full panorama, whose first and last columns are neighbours), "
                       "found " +
                           doc["horizontal_fov_deg"].dump());
        scan.horizontalFovDeg = fov;
    }
    return scan;
}

void writeScanSidecar(const std::filesystem::path& imagePath, const ScanInfo& scan) {
    const std::filesystem::path path = sidecarPathFor(imagePath);
    const bool finite = std::all_of(scan.scanner.begin(), scan.scanner.end(),
                                    [](double v) { return std::isfinite(v); }) &&
                        std::all_of(scan.transform.begin(), scan.transform.end(),
                                    [](double v) { return std::isfinite(v); });
    if (!finite)
        throw RuntimeError(path.string() + ": scan '" + scan.name +
                           "' has a non-finite scanner position or transform; JSON cannot hold it");
    if (scan.horizontalFovDeg != 0 && !(scan.horizontalFovDeg > 0 && scan.horizontalFovDeg <= 360))
        throw RuntimeError(path.string() + ": scan '" + scan.name + "' has a horizontal field of "
                           "view of " + number(scan.horizontalFovDeg) +
                           " degrees; a sidecar holds one in (0, 360]");
    // Written by hand rather than dump(2) so the transform reads as a 4x4 matrix; each value still
    // goes through nlohmann, which escapes strings and prints doubles round-trip exact.
    std::string text = "{\n";
    text += "  \"format\": " + nlohmann::json(kFormat).dump() + ",\n";
    text += "  \"version\": " + std::to_string(kVersion) + ",\n";
    text += "  \"name\": " + nlohmann::json(scan.name).dump() + ",\n";
    text += "  \"width\": " + std::to_string(scan.width) + ",\n";
    text += "  \"height\": " + std::to_string(scan.height) + ",\n";
    text += "  \"scanner\": [" + number(scan.scanner[0]) + ", " + number(scan.scanner[1]) + ", " +
            number(scan.scanner[2]) + "],\n";
    text += "  \"transform\": [";
    for (std::size_t i = 0; i < scan.transform.size(); ++i) {
        if (i > 0) text += i % 4 == 0 ? ",\n                " : ", ";
        text += number(scan.transform[i]);
    }
    text += "]";
    // Only when stated, so the sidecar of a scan without one keeps its bytes.
    if (scan.horizontalFovDeg != 0)
        text += ",\n  \"horizontal_fov_deg\": " + number(scan.horizontalFovDeg);
    text += "\n}\n";
    writeFileAtomically(path, text);
}

} // namespace rf
