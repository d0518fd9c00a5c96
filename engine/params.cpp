/// @file
/// @brief Parameter value access, byte-size parsing and formatting.
#include "engine/params.h"

#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <stdexcept>

namespace rf {

std::string_view paramTypeName(ParamType type) {
    switch (type) {
    case ParamType::Int: return "integer";
    case ParamType::Double: return "number";
    case ParamType::Bool: return "boolean";
    case ParamType::String: return "string";
    case ParamType::DoubleList: return "list of numbers";
    case ParamType::StringList: return "list of strings";
    case ParamType::Size: return "byte size";
    }
    return "?";
}

static std::string formatDouble(double v) {
    // %.17g round-trips, but most parameters are short decimals; prefer the shortest exact form.
    char buf[64];
    for (int precision = 6; precision <= 17; ++precision) {
        std::snprintf(buf, sizeof buf, "%.*g", precision, v);
        if (std::strtod(buf, nullptr) == v) break;
    }
    return buf;
}

std::string formatParamValue(const ParamValue& value) {
    struct Visitor {
        std::string operator()(std::int64_t v) const { return std::to_string(v); }
        std::string operator()(double v) const { return formatDouble(v); }
        std::string operator()(bool v) const { return v ? "true" : "false"; }
        std::string operator()(const std::string& v) const { return "\"" + v + "\""; }
        std::string operator()(const std::vector<double>& v) const {
            std::string s = "[";
            for (std::size_t i = 0; i < v.size(); ++i) s += (i ? ", " : "") + formatDouble(v[i]);
            return s + "]";
        }
        std::string operator()(const std::vector<std::string>& v) const {
            std::string s = "[";
            for (std::size_t i = 0; i < v.size(); ++i) s += (i ? ", \"" : "\"") + v[i] + "\"";
            return s + "]";
        }
    };
    return std::visit(Visitor{}, value);
}

const ParamValue& Params::get(std::string_view name) const {
    auto it = mValues.find(std::string(name));
    if (it == mValues.end()) throw std::logic_error("no parameter '" + std::string(name) + "'");
    return it->second;
}

template <class T>
static const T& typed(const ParamValue& v, std::string_view name) {
    if (auto* p = std::get_if<T>(&v)) return *p;
    throw std::logic_error("parameter '" + std::string(name) + "' has another type");
}

std::int64_t Params::getInt(std::string_view name) const { return typed<std::int64_t>(get(name), name); }
double Params::getDouble(std::string_view name) const {
    const auto& v = get(name);
    if (auto* i = std::get_if<std::int64_t>(&v)) return static_cast<double>(*i);
    return typed<double>(v, name);
}
bool Params::getBool(std::string_view name) const { return typed<bool>(get(name), name); }
const std::string& Params::getString(std::string_view name) const {
    return typed<std::string>(get(name), name);
}
const std::vector<double>& Params::getDoubleList(std::string_view name) const {
    return typed<std::vector<double>>(get(name), name);
}
const std::vector<std::string>& Params::getStringList(std::string_view name) const {
    return typed<std::vector<std::string>>(get(name), name);
}
std::uint64_t Params::getSize(std::string_view name) const {
    return static_cast<std::uint64_t>(typed<std::int64_t>(get(name), name));
}

ParamSpec paramSpec(std::string_view name, ParamType type, std::optional<ParamValue> defaultValue,
                    std::string_view unit, std::string_view doc, std::optional<double> min,
                    std::optional<double> max, std::vector<std::string_view> choices) {
    ParamSpec p;
    p.name = name;
    p.type = type;
    p.defaultValue = std::move(defaultValue);
    p.unit = unit;
    p.doc = doc;
    p.min = min;
    p.max = max;
    p.choices = std::move(choices);
    return p;
}

std::optional<std::uint64_t> parseByteSize(std::string_view text) {
    std::size_t i = 0;
    while (i < text.size() && std::isspace(static_cast<unsigned char>(text[i]))) ++i;
    std::size_t start = i;
    while (i < text.size() && (std::isdigit(static_cast<unsigned char>(text[i])) || text[i] == '.')) ++i;
    if (i == start) return std::nullopt;
    // from_chars, unlike stod, must consume every digit and dot ("1.2.3" is not 1.2) and does not
    // depend on the C locale's decimal separator.
    double number = 0;
    auto [end, ec] = std::from_chars(text.data() + start, text.data() + i, number);
    if (ec != std::errc() || end != text.data() + i) return std::nullopt;
    while (i < text.size() && std::isspace(static_cast<unsigned char>(text[i]))) ++i;
    std::string unit;
    for (; i < text.size(); ++i) {
        if (std::isspace(static_cast<unsigned char>(text[i]))) break;
        unit += static_cast<char>(std::tolower(static_cast<unsigned char>(text[i])));
    }
    while (i < text.size() && std::isspace(static_cast<unsigned char>(text[i]))) ++i;
    if (i != text.size()) return std::nullopt;
    double multiplier = 0;
    if (unit.empty() || unit == "b") multiplier = 1;
    else if (unit == "k" || unit == "kb" || unit == "kib") multiplier = 1024.0;
    else if (unit == "m" || unit == "mb" || unit == "mib") multiplier = 1024.0 * 1024;
    else if (unit == "g" || unit == "gb" || unit == "gib") multiplier = 1024.0 * 1024 * 1024;
    else if (unit == "t" || unit == "tb" || unit == "tib") multiplier = 1024.0 * 1024 * 1024 * 1024;
    else return std::nullopt;
    double bytes = number * multiplier;
    if (!std::isfinite(bytes) || bytes < 0 || bytes > 9.0e18) return std::nullopt;
    return static_cast<std::uint64_t>(std::llround(bytes));
}

std::string formatBytes(std::uint64_t bytes) {
    const char* units[] = {"B", "KiB", "MiB", "GiB", "TiB"};
    char buf[32];
    if (bytes < 1024) {
        std::snprintf(buf, sizeof buf, "%llu B", static_cast<unsigned long long>(bytes));
        return buf;
    }
    double v = static_cast<double>(bytes);
    int u = 0;
    while (v >= 1024.0 && u < 4) {
        v /= 1024.0;
        ++u;
    }
    // Three significant digits; a value that would round up to "1024" reads better one unit up.
    if (v >= 1023.5 && u < 4) {
        v /= 1024.0;
        ++u;
    }
    int decimals = v < 9.995 ? 2 : v < 99.95 ? 1 : 0;
    std::snprintf(buf, sizeof buf, "%.*f %s", decimals, v, units[u]);
    return buf;
}

} // namespace rf
