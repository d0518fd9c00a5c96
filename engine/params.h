/// @file
/// @brief Operator parameters: their declared specs (which generate `rangeflow ops` and the docs)
/// and the validated values an operator is constructed with.
#pragma once

#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

namespace rf {

enum class ParamType {
    Int,         ///< whole number (YAML integer)
    Double,      ///< real number (YAML integer or float)
    Bool,        ///< true / false
    String,      ///< any scalar taken as text (after ${var} substitution)
    DoubleList,  ///< sequence of numbers, e.g. [1, 0, 0, 0, ...]
    StringList,  ///< a string or a sequence of strings (one string becomes a list of one)
    Size,        ///< byte size: integer or text with unit, "64MiB", "1GiB", "512k"
};

/// Human-readable name of a type ("integer", "number", ...), for messages and `rangeflow ops`.
std::string_view paramTypeName(ParamType type);

using ParamValue =
    std::variant<std::int64_t, double, bool, std::string, std::vector<double>, std::vector<std::string>>;

/// One declared parameter. A parameter without a default is required.
struct ParamSpec {
    std::string_view name;
    ParamType type = ParamType::Double;
    std::optional<ParamValue> defaultValue;  ///< nullopt = required
    std::string_view unit;                   ///< "m", "bytes", "" when unitless
    std::string_view doc;                    ///< one line
    std::optional<double> min, max;          ///< inclusive numeric range (Int, Double, Size)
    std::vector<std::string_view> choices;   ///< allowed values for a String, empty = any
};

/// A ParamSpec with every field given, in declaration order (so a spec list reads as a table).
ParamSpec paramSpec(std::string_view name, ParamType type, std::optional<ParamValue> defaultValue,
                    std::string_view unit, std::string_view doc,
                    std::optional<double> min = std::nullopt,
                    std::optional<double> max = std::nullopt,
                    std::vector<std::string_view> choices = {});

/// Text form of a value for `plan`/`ops` ("2", "0.03", "true", "[1, 2]", "\"x\"").
std::string formatParamValue(const ParamValue& value);

/// Validated parameter values of one node: every declared parameter is present (given or default)
/// and of its declared type. Getters throw std::logic_error on a programming error (wrong name
/// or type), never on user input, which was validated when the graph loaded.
class Params {
public:
    void set(std::string name, ParamValue value) { mValues[std::move(name)] = std::move(value); }
    bool has(std::string_view name) const { return mValues.find(std::string(name)) != mValues.end(); }

    std::int64_t getInt(std::string_view name) const;
    double getDouble(std::string_view name) const;   ///< also accepts an Int value
    bool getBool(std::string_view name) const;
    const std::string& getString(std::string_view name) const;
    const std::vector<double>& getDoubleList(std::string_view name) const;
    const std::vector<std::string>& getStringList(std::string_view name) const;
    std::uint64_t getSize(std::string_view name) const;  ///< Size params are stored as Int bytes

    const std::map<std::string, ParamValue>& values() const { return mValues; }

private:
    const ParamValue& get(std::string_view name) const;
    std::map<std::string, ParamValue> mValues;
};

/// Parses "1GiB", "200MiB", "64M", "4096", "1.5G" (binary multiples, case-insensitive units:
/// k/K/KiB/KB, M/MiB/MB, G/GiB/GB, T...). @return nullopt if it is not a size.
std::optional<std::uint64_t> parseByteSize(std::string_view text);

/// "1.00 GiB", "200 MiB", "512 B": for messages and tables.
std::string formatBytes(std::uint64_t bytes);

} // namespace rf
