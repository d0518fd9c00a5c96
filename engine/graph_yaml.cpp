/// @file
/// @brief The YAML graph and settings loader: shape checks, variable substitution and typed
/// parameter reading, each error at the YAML node it is about.
#include "engine/graph_yaml.h"

#include <yaml-cpp/eventhandler.h>
#include <yaml-cpp/parser.h>
#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <optional>
#include <sstream>
#include <string_view>
#include <system_error>
#include <vector>

namespace rf {

namespace {

const std::vector<std::string> kTopKeys = {"variables", "settings", "nodes"};
const std::vector<std::string> kNodeKeys = {"id", "op", "inputs", "params", "checkpoint"};
const std::vector<std::string> kSettingsKeys = {"memory", "threads", "work", "tile_rows",
                                                "tile_bytes"};

std::optional<std::int64_t> parseInt(std::string_view text) {
    if (!text.empty() && text[0] == '+') text.remove_prefix(1);
    std::int64_t value = 0;
    auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), value);
    if (text.empty() || ec != std::errc() || end != text.data() + text.size()) return std::nullopt;
    return value;
}

std::optional<double> parseNumber(std::string_view text) {
    if (!text.empty() && text[0] == '+') text.remove_prefix(1);
    double value = 0;
    auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), value);
    if (text.empty() || ec != std::errc() || end != text.data() + text.size() ||
        !std::isfinite(value))
        return std::nullopt;
    return value;
}

std::optional<bool> parseBool(std::string_view text) {
    if (text == "true" || text == "True" || text == "TRUE") return true;
    if (text == "false" || text == "False" || text == "FALSE") return false;
    return std::nullopt;
}

bool isVariableName(std::string_view name) {
    auto isLetter = [](char c) {
        return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || c == '_';
    };
    if (name.empty() || !isLetter(name[0])) return false;
    for (char c : name)
        if (!isLetter(c) && !(c >= '0' && c <= '9')) return false;
    return true;
}

std::string withArticle(ParamType type) {
    std::string name(paramTypeName(type));
    return (std::string_view("aeiou").find(name[0]) != std::string_view::npos ? "an " : "a ") +
           name;
}

std::string joined(const std::vector<std::string>& names) {
    std::string s;
    for (const auto& n : names) s += (s.empty() ? "" : ", ") + n;
    return s;
}

struct MapEntry {
    std::string key;
    YAML::Node keyNode;
    YAML::Node value;
};

const MapEntry* findEntry(const std::vector<MapEntry>& entries, std::string_view key) {
    for (const auto& e : entries)
        if (e.key == key) return &e;
    return nullptr;
}

class Loader {
public:
    Loader(std::string file, const Variables& vars) : mFile(std::move(file)), mVars(vars) {}

    GraphSpec readGraph(const YAML::Node& root, const Registry& registry) {
        if (root.IsNull())
            fail(root, "empty graph: expected a map with 'nodes:' (and optionally 'settings:')");
        if (!root.IsMap()) fail(root, "a graph must be a map with keys: " + joined(kTopKeys));
        auto entries = readMap(root, "");
        checkKeys(entries, kTopKeys, "", "unknown top-level key");
        GraphSpec graph;
        graph.file = mFile;
        if (const MapEntry* variables = findEntry(entries, "variables"))
            readVariableDefaults(variables->value);
        if (const MapEntry* settings = findEntry(entries, "settings"))
            graph.settings = readSettings(settings->value, "settings: ");
        const MapEntry* nodes = findEntry(entries, "nodes");
        if (!nodes) fail(root, "missing 'nodes' (a graph needs a list of nodes)");
        if (nodes->value.IsNull() || (nodes->value.IsSequence() && nodes->value.size() == 0))
            fail(nodes->value, "'nodes' is empty: a graph needs at least one node");
        if (!nodes->value.IsSequence())
            fail(nodes->value, "'nodes' must be a list of nodes, got " + describe(nodes->value));
        std::size_t index = 0;
        for (const auto& node : nodes->value)
            graph.nodes.push_back(readNode(node, index++, registry));
        return graph;
    }

    RunSettings readSettingsDocument(const YAML::Node& root) const {
        if (root.IsNull()) return {};
        return readSettings(root, "");
    }

private:
    Location at(const YAML::Node& node) const {
        YAML::Mark mark = node.Mark();
        // An empty document has no mark; its first line is the honest place.
        if (mark.is_null()) return {mFile, 1, 1};
        return {mFile, mark.line + 1, mark.column + 1};
    }

    [[noreturn]] void fail(const YAML::Node& node, const std::string& message) const {
        throw GraphError(at(node), message);
    }

    static std::string describe(const YAML::Node& node) {
        if (node.IsMap()) return "a map";
        if (node.IsSequence()) return "a list";
        if (node.IsNull()) return "nothing";
        return "'" + node.Scalar() + "'";
    }

    // yaml-cpp keeps repeated keys and allows non-scalar ones; both are mistakes in a graph.
    std::vector<MapEntry> readMap(const YAML::Node& map, const std::string& prefix) const {
        std::vector<MapEntry> entries;
        for (const auto& kv : map) {
            if (!kv.first.IsScalar())
                fail(kv.first, prefix + "keys must be plain names, got " + describe(kv.first));
            const std::string& key = kv.first.Scalar();
            if (findEntry(entries, key)) fail(kv.first, prefix + "duplicate key '" + key + "'");
            entries.push_back({key, kv.first, kv.second});
        }
        return entries;
    }

    void checkKeys(const std::vector<MapEntry>& entries, const std::vector<std::string>& valid,
                   const std::string& prefix, const std::string& what) const {
        for (const auto& e : entries)
            if (std::find(valid.begin(), valid.end(), e.key) == valid.end())
                fail(e.keyNode,
                     prefix + what + " '" + e.key + "' " + suggestName(e.key, valid, "valid keys"));
    }

    // Defaults only: a --var of the same name wins.
    void readVariableDefaults(const YAML::Node& map) {
        if (map.IsNull()) return;
        if (!map.IsMap())
            fail(map, "'variables' must be a map of NAME: default value, got " + describe(map));
        for (const auto& e : readMap(map, "variables: ")) {
            if (!isVariableName(e.key))
                fail(e.keyNode, "variables: bad variable name '" + e.key +
                                    "' (names are letters, digits and '_')");
            if (!e.value.IsScalar())
                fail(e.value, "variables: " + e.key + " must be a single value, got " +
                                  describe(e.value));
            mVars.emplace(e.key, e.value.Scalar());
        }
    }

    // `subject` says whose value this is ("settings: work"), to start messages with.
    std::string substitute(const YAML::Node& scalar, const std::string& subject) const {
        const std::string& text = scalar.Scalar();
        std::string out;
        for (std::size_t i = 0; i < text.size(); ++i) {
            if (text[i] != '$' || i + 1 == text.size() ||
                (text[i + 1] != '$' && text[i + 1] != '{')) {
                out += text[i];
                continue;
            }
            if (text[i + 1] == '$') {
                out += '$';
                ++i;
                continue;
            }
            std::size_t close = text.find('}', i + 2);
            if (close == std::string::npos)
                fail(scalar, subject + ": unterminated variable reference in '" + text +
                                 "' (write ${NAME}, or $$ for a literal $)");
            std::string name = text.substr(i + 2, close - i - 2);
            if (!isVariableName(name))
                fail(scalar, subject + ": bad variable name '" + name + "' in '" + text +
                                 "' (names are letters, digits and '_'; write $$ for a literal $)");
            auto it = mVars.find(name);
            if (it == mVars.end()) {
                std::vector<std::string> defined;
                for (const auto& v : mVars) defined.push_back(v.first);
                fail(scalar, subject + ": undefined variable '" + name + "' " +
                                 suggestName(name, defined, "defined") + "; pass it with --var " +
                                 name + "=VALUE");
            }
            out += it->second;
            i = close;
        }
        return out;
    }

    // --- settings -------------------------------------------------------------------------

    std::uint64_t readSizeSetting(const MapEntry& e, const std::string& prefix) const {
        std::string text = settingText(e, prefix, "a byte size such as 1GiB or 512MiB");
        auto bytes = parseByteSize(text);
        if (!bytes)
            fail(e.value, prefix + e.key + " must be a byte size such as 1GiB or 512MiB, got '" +
                              text + "'");
        if (*bytes == 0) fail(e.value, prefix + e.key + " must be more than 0 bytes");
        return *bytes;
    }

    int readCountSetting(const MapEntry& e, const std::string& prefix) const {
        std::string text = settingText(e, prefix, "an integer of at least 1");
        auto value = parseInt(text);
        if (!value || *value < 1 || *value > std::numeric_limits<int>::max())
            fail(e.value, prefix + e.key + " must be an integer between 1 and " +
                              std::to_string(std::numeric_limits<int>::max()) + ", got '" + text +
                              "'");
        return static_cast<int>(*value);
    }

    std::string settingText(const MapEntry& e, const std::string& prefix,
                            const std::string& expected) const {
        if (!e.value.IsScalar())
            fail(e.value, prefix + e.key + " must be " + expected + ", got " + describe(e.value));
        return substitute(e.value, prefix + e.key);
    }

    RunSettings readSettings(const YAML::Node& node, const std::string& prefix) const {
        RunSettings settings;
        if (node.IsNull()) return settings;
        if (!node.IsMap())
            fail(node, prefix + "settings must be a map with keys: " + joined(kSettingsKeys) +
                           ", got " + describe(node));
        auto entries = readMap(node, prefix);
        checkKeys(entries, kSettingsKeys, prefix, "unknown key");
        for (const auto& e : entries) {
            if (e.key == "memory")
                settings.memoryBytes = readSizeSetting(e, prefix);
            else if (e.key == "tile_bytes")
                settings.tileBytes = readSizeSetting(e, prefix);
            else if (e.key == "threads")
                settings.threads = readCountSetting(e, prefix);
            else if (e.key == "tile_rows")
                settings.tileRows = readCountSetting(e, prefix);
            else if (e.key == "work") {
                std::string dir = settingText(e, prefix, "a directory path");
                if (dir.empty()) fail(e.value, prefix + "work must be a directory path, got ''");
                settings.workDir = dir;
            }
        }
        return settings;
    }

    // --- nodes ----------------------------------------------------------------------------

    NodeSpec readNode(const YAML::Node& node, std::size_t index, const Registry& registry) const {
        std::string number = "node #" + std::to_string(index + 1);
        if (!node.IsMap())
            fail(node, number + " must be a map with keys: " + joined(kNodeKeys) + ", got " +
                           describe(node));
        auto entries = readMap(node, number + ": ");
        const MapEntry* id = findEntry(entries, "id");
        std::string label =
            id && id->value.IsScalar() ? "node '" + id->value.Scalar() + "'" : number;
        checkKeys(entries, kNodeKeys, label + ": ", "unknown key");

        NodeSpec spec;
        if (!id) fail(node, number + ": missing 'id'");
        if (!id->value.IsScalar())
            fail(id->value, number + ": id must be a name, got " + describe(id->value));
        spec.id = id->value.Scalar();
        if (!isValidNodeId(spec.id))
            fail(id->value,
                 number + ": bad id '" + spec.id +
                     "' (ids are letters, digits, '_' and '-', starting with a letter or '_')");
        spec.where = at(id->value);

        const MapEntry* op = findEntry(entries, "op");
        if (!op)
            fail(node, label + ": missing 'op' " + suggestName("", opNames(registry), "known ops"));
        if (!op->value.IsScalar())
            fail(op->value, label + ": op must be a name, got " + describe(op->value));
        spec.op = op->value.Scalar();
        spec.opWhere = at(op->value);
        const OperatorEntry* entry = registry.find(spec.op);
        if (!entry)
            fail(op->value, label + ": unknown op '" + spec.op + "' " +
                                suggestName(spec.op, opNames(registry)));

        if (const MapEntry* inputs = findEntry(entries, "inputs"))
            readInputs(inputs->value, label, spec);
        if (const MapEntry* checkpoint = findEntry(entries, "checkpoint")) {
            spec.checkpointWhere = at(checkpoint->value);
            bool value = false;
            if (!checkpoint->value.IsScalar() || !YAML::convert<bool>::decode(checkpoint->value, value))
                fail(checkpoint->value,
                     label + ": checkpoint must be true or false, got " + describe(checkpoint->value));
            spec.checkpoint = value;
        }
        const MapEntry* params = findEntry(entries, "params");
        readParams(params ? params->value : YAML::Node(), params ? params->value : node, label,
                   entry->spec, spec);
        return spec;
    }

    static std::vector<std::string> opNames(const Registry& registry) {
        std::vector<std::string> names;
        for (const auto* e : registry.entries()) names.emplace_back(e->spec.op);
        return names;
    }

    void readInputs(const YAML::Node& inputs, const std::string& label, NodeSpec& spec) const {
        auto add = [&](const YAML::Node& input) {
            if (!input.IsScalar())
                fail(input, label + ": an input must be a node id (or id.port), got " + describe(input));
            auto [id, port] = splitInputRef(input.Scalar());
            if (port.empty() && input.Scalar().find('.') != std::string::npos)
                fail(input, label + ": input '" + input.Scalar() + "' names no port after the "
                            "'.' (write the node id alone for its first output, or id.port)");
            spec.inputs.push_back(std::move(id));
            spec.inputPorts.push_back(std::move(port));
            spec.inputWhere.push_back(at(input));
        };
        if (inputs.IsNull()) return;
        if (inputs.IsScalar())
            add(inputs);
        else if (inputs.IsSequence())
            for (const auto& input : inputs) add(input);
        else
            fail(inputs, label + ": inputs must be a node id or a list of them, got a map");
    }

    // `place` is where a missing parameter is reported: the params map, or the node without one.
    void readParams(const YAML::Node& params, const YAML::Node& place, const std::string& label,
                    const OperatorSpec& op, NodeSpec& spec) const {
        std::vector<MapEntry> entries;
        if (params.IsDefined() && !params.IsNull()) {
            if (!params.IsMap())
                fail(params, label + ": params must be a map, got " + describe(params));
            entries = readMap(params, label + ": params: ");
        }
        std::vector<std::string> known;
        for (const auto& p : op.params) known.emplace_back(p.name);
        for (const auto& e : entries) {
            auto declared = std::find_if(op.params.begin(), op.params.end(),
                                         [&](const ParamSpec& p) { return p.name == e.key; });
            if (declared == op.params.end())
                fail(e.keyNode, label + ": unknown parameter '" + e.key + "' for op '" +
                                    std::string(op.op) + "' " + suggestName(e.key, known));
            std::string subject =
                label + ": parameter '" + e.key + "' of op '" + std::string(op.op) + "'";
            spec.params.set(e.key, readValue(e.value, *declared, subject));
            spec.paramWhere[e.key] = at(e.value);
        }
        for (const auto& p : op.params) {
            if (findEntry(entries, p.name)) continue;
            if (!p.defaultValue)
                fail(place, label + ": missing required parameter '" + std::string(p.name) + "' (" +
                                std::string(paramTypeName(p.type)) + (p.doc.empty() ? "" : ": ") +
                                std::string(p.doc) + ") of op '" + std::string(op.op) + "'");
            spec.params.set(std::string(p.name), *p.defaultValue);
        }
    }

    ParamValue readValue(const YAML::Node& value, const ParamSpec& p,
                         const std::string& subject) const {
        std::string expected = withArticle(p.type);
        if (value.IsNull()) fail(value, subject + " has no value (expected " + expected + ")");
        if (p.type == ParamType::DoubleList) {
            if (!value.IsSequence())
                fail(value,
                     subject + " must be " + expected + " such as [1, 2], got " + describe(value));
            std::vector<double> list;
            for (const auto& element : value) {
                std::string what = subject + ": element " + std::to_string(list.size() + 1);
                std::string text = element.IsScalar() ? substitute(element, what) : "";
                auto number = element.IsScalar() ? parseNumber(text) : std::nullopt;
                if (!number)
                    fail(element, what + " must be a number, got " +
                                      (element.IsScalar() ? "'" + text + "'" : describe(element)));
                list.push_back(*number);
            }
            return list;
        }
        if (p.type == ParamType::StringList) {
            std::vector<std::string> list;
            if (value.IsScalar()) return std::vector<std::string>{substitute(value, subject)};
            if (!value.IsSequence()) fail(value, subject + " must be " + expected + ", got a map");
            for (const auto& element : value) {
                std::string what = subject + ": element " + std::to_string(list.size() + 1);
                if (!element.IsScalar())
                    fail(element, what + " must be a string, got " + describe(element));
                list.push_back(substitute(element, what));
            }
            return list;
        }
        if (!value.IsScalar())
            fail(value, subject + " must be " + expected + ", got " + describe(value));
        std::string text = substitute(value, subject);
        std::optional<ParamValue> read;
        std::string example;
        switch (p.type) {
        case ParamType::Int:
            if (auto v = parseInt(text)) read = *v;
            break;
        case ParamType::Double:
            if (auto v = parseNumber(text)) read = *v;
            break;
        case ParamType::Bool:
            if (auto v = parseBool(text)) read = *v;
            example = " (true or false)";
            break;
        case ParamType::Size:
            // parseByteSize stays below 9e18, so every size fits the int64 Params stores.
            if (auto v = parseByteSize(text)) read = static_cast<std::int64_t>(*v);
            example = " such as 4096 or 64MiB";
            break;
        case ParamType::String:
        case ParamType::DoubleList:
        case ParamType::StringList: read = text; break;
        }
        if (!read) fail(value, subject + " must be " + expected + example + ", got '" + text + "'");
        return *read;
    }

    std::string mFile;
    Variables mVars;
};

/// Counts how deep collections nest as yaml-cpp's parser reports them, and stops it at the
/// first one past kMaxYamlNesting. yaml-cpp builds nodes by recursion, one level per collection,
/// so the depth must be bounded before YAML::Load builds anything.
class NestingGuard final : public YAML::EventHandler {
public:
    explicit NestingGuard(std::string file) : mFile(std::move(file)) {}

    void OnDocumentStart(const YAML::Mark&) override {}
    void OnDocumentEnd() override {}
    void OnNull(const YAML::Mark&, YAML::anchor_t) override {}
    void OnAlias(const YAML::Mark&, YAML::anchor_t) override {}
    void OnScalar(const YAML::Mark&, const std::string&, YAML::anchor_t,
                  const std::string&) override {}
    void OnSequenceStart(const YAML::Mark& mark, const std::string&, YAML::anchor_t,
                         YAML::EmitterStyle::value) override {
        enter(mark, "list");
    }
    void OnSequenceEnd() override { --mDepth; }
    void OnMapStart(const YAML::Mark& mark, const std::string&, YAML::anchor_t,
                    YAML::EmitterStyle::value) override {
        enter(mark, "map");
    }
    void OnMapEnd() override { --mDepth; }

private:
    void enter(const YAML::Mark& mark, const char* what) {
        if (++mDepth <= kMaxYamlNesting) return;
        throw GraphError({mFile, mark.line + 1, mark.column + 1},
                         std::string("this ") + what + " is nested " + std::to_string(mDepth) +
                             " levels deep; at most " + std::to_string(kMaxYamlNesting) +
                             " are accepted (a graph needs 5: top level, nodes, node, params, "
                             "list). Is a bracket or an indentation wrong?");
    }

    std::string mFile;
    int mDepth = 0;
};

YAML::Node parseYaml(const std::string& text, const std::string& file) {
    if (text.size() > kMaxYamlBytes)
        throw GraphError({file}, "the file is " + std::to_string(text.size()) +
                                     " bytes; at most " + std::to_string(kMaxYamlBytes) +
                                     " are read (a graph or settings file is a few KiB; is this "
                                     "the right file?)");
    try {
        // Only the first document, as YAML::Load reads.
        std::istringstream stream(text);
        YAML::Parser parser(stream);
        NestingGuard guard(file);
        parser.HandleNextDocument(guard);
        return YAML::Load(text);
    } catch (const YAML::Exception& e) {
        Location where{file, 0, 0};
        if (!e.mark.is_null()) where = {file, e.mark.line + 1, e.mark.column + 1};
        throw GraphError(where, "YAML syntax error: " + e.msg);
    }
}

std::string readTextFile(const std::string& path, const std::string& what) {
    std::error_code ec;
    if (std::filesystem::is_directory(path, ec))
        throw GraphError({path}, "cannot open " + what + ": it is a directory");
    // Checked before reading: a large file given by mistake is refused, not read into memory.
    if (const auto size = std::filesystem::file_size(path, ec); !ec && size > kMaxYamlBytes)
        throw GraphError({path}, "the file is " + std::to_string(size) + " bytes; at most " +
                                     std::to_string(kMaxYamlBytes) + " are read (a graph or "
                                     "settings file is a few KiB; is this the right file?)");
    std::ifstream in(path, std::ios::binary);
    if (!in) {
        int error = errno;
        throw GraphError({path}, "cannot open " + what + ": " +
                                     std::generic_category().message(error ? error : ENOENT));
    }
    std::ostringstream text;
    text << in.rdbuf();
    if (in.bad()) throw GraphError({path}, "cannot read " + what);
    return text.str();
}

} // namespace

GraphSpec loadGraphText(const std::string& text, const std::string& file, const Variables& vars,
                        const Registry& registry) {
    GraphSpec graph = Loader(file, vars).readGraph(parseYaml(text, file), registry);
    validateGraph(graph, registry);
    return graph;
}

GraphSpec loadGraphFile(const std::string& path, const Variables& vars, const Registry& registry) {
    return loadGraphText(readTextFile(path, "graph file"), path, vars, registry);
}

RunSettings loadSettingsFile(const std::string& path) {
    Variables none;
    return Loader(path, none)
        .readSettingsDocument(parseYaml(readTextFile(path, "settings file"), path));
}

} // namespace rf
