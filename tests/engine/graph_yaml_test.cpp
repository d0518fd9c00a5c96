/// @file
/// @brief The YAML graph loader and validateGraph against a small test registry, including every
/// file in tests/graphs/bad/ (graph errors as data).
///
/// The test registry (the only ops tests/graphs/bad/ may use):
///   src     source, out: tile; path (string, required), pattern (string: ramp|noise, ramp)
///   half    in: tile -> out: tile; step (integer >= 1, default 2)
///   merge   a: tile, b: tile -> out: tile
///   affine  in: tile -> out: tile; matrix (list of numbers, required), scale (number 0..10, 1)
///   cache   in: tile -> out: tile; budget (byte size >= 4096, 1MiB), verbose (boolean, false),
///           tags (list of strings: a|b|c, [])
///   capped  in: tile -> out: tile; step (integer, 1); its constructor rejects step > 100
///   mesher  in: mesh -> out: mesh
///   edger   in: tile -> out: tile, edges: mesh (two output ports)
///   sink    in: tile, no outputs; path (string, required)
/// Bad graphs are loaded with the variables {in: "x"}.
#include "engine/graph_yaml.h"

#include "tests/support/temp_dir.h"

#include <catch2/catch.hpp>

#include <algorithm>
#include <filesystem>
#include <fstream>

namespace {

using namespace rf;

ParamValue intValue(std::int64_t v) { return v; }

// Plain assignments: GCC 12 flags designated initializers that leave members out.
ParamSpec param(std::string_view name, ParamType type, std::optional<ParamValue> defaultValue = {},
                std::optional<double> min = {}, std::optional<double> max = {},
                std::vector<std::string_view> choices = {}) {
    ParamSpec p;
    p.name = name;
    p.type = type;
    p.defaultValue = std::move(defaultValue);
    p.doc = "test parameter";
    p.min = min;
    p.max = max;
    p.choices = std::move(choices);
    return p;
}

OperatorSpec opSpec(std::string_view op, std::vector<PortSpec> inputs,
                    std::vector<PortSpec> outputs, std::vector<ParamSpec> params) {
    OperatorSpec spec;
    spec.op = op;
    spec.summary = "test op";
    spec.inputs = std::move(inputs);
    spec.outputs = std::move(outputs);
    spec.params = std::move(params);
    return spec;
}

OperatorSpec tileOp(std::string_view op, std::vector<ParamSpec> params) {
    return opSpec(op, {{"in", "tile"}}, {{"out", "tile"}}, std::move(params));
}

class Src final : public Source {
public:
    static OperatorSpec spec() {
        return opSpec(
            "src", {}, {{"out", "tile"}},
            {param("path", ParamType::String),
             param("pattern", ParamType::String, std::string("ramp"), {}, {}, {"ramp", "noise"})});
    }
    explicit Src(const Params&) {}
    // Loading never runs a graph: a source without streams is all these tests need.
    std::vector<StreamInfo> discover(Context&) override { return {}; }
    std::size_t chunkBytesBound(const StreamInfo&, Context&) const override { return 0; }
    std::unique_ptr<StreamProducer> openStream(const StreamInfo&, Context&) override {
        throw std::logic_error("src has no streams");
    }
};

class PassThrough : public Operator {
public:
    void process(const Chunk& in, Emitter& out) override { out.emit(in.payload); }
};

class Half final : public PassThrough {
public:
    static OperatorSpec spec() {
        return tileOp("half", {param("step", ParamType::Int, intValue(2), 1.0)});
    }
    explicit Half(const Params&) {}
};

class Merge final : public PassThrough {
public:
    static OperatorSpec spec() {
        return opSpec("merge", {{"a", "tile"}, {"b", "tile"}}, {{"out", "tile"}}, {});
    }
    explicit Merge(const Params&) {}
};

class Affine final : public PassThrough {
public:
    static OperatorSpec spec() {
        return tileOp("affine", {param("matrix", ParamType::DoubleList),
                                 param("scale", ParamType::Double, 1.0, 0.0, 10.0)});
    }
    explicit Affine(const Params&) {}
};

class Cache final : public PassThrough {
public:
    static OperatorSpec spec() {
        return tileOp("cache", {param("budget", ParamType::Size, intValue(1 << 20), 4096.0),
                                param("verbose", ParamType::Bool, false),
                                param("tags", ParamType::StringList, std::vector<std::string>{}, {},
                                      {}, {"a", "b", "c"})});
    }
    explicit Cache(const Params&) {}
};

class Capped final : public PassThrough {
public:
    static OperatorSpec spec() {
        return tileOp("capped", {param("step", ParamType::Int, intValue(1))});
    }
    explicit Capped(const Params& params) {
        ++constructed;
        if (params.getInt("step") > 100) throw ParamError("step", "must be at most 100 here");
    }
    static inline int constructed = 0;
};

class Mesher final : public PassThrough {
public:
    static OperatorSpec spec() { return opSpec("mesher", {{"in", "mesh"}}, {{"out", "mesh"}}, {}); }
    explicit Mesher(const Params&) {}
};

class Edger final : public PassThrough {
public:
    static OperatorSpec spec() {
        return opSpec("edger", {{"in", "tile"}}, {{"out", "tile"}, {"edges", "mesh"}}, {});
    }
    explicit Edger(const Params&) {}
};

class Sink final : public Operator {
public:
    static OperatorSpec spec() {
        OperatorSpec spec =
            opSpec("sink", {{"in", "tile"}}, {}, {param("path", ParamType::String)});
        spec.concurrency = Concurrency::Serial;
        return spec;
    }
    explicit Sink(const Params&) {}
    void process(const Chunk&, Emitter&) override {}
};

const Registry& testRegistry() {
    static const Registry registry = [] {
        Registry r;
        r.add<Src>();
        r.add<Half>();
        r.add<Merge>();
        r.add<Affine>();
        r.add<Cache>();
        r.add<Capped>();
        r.add<Mesher>();
        r.add<Edger>();
        r.add<Sink>();
        return r;
    }();
    return registry;
}

GraphSpec load(const std::string& text, const Variables& vars = {{"in", "x"}}) {
    return loadGraphText(text, "g.yaml", vars, testRegistry());
}

std::string loadError(const std::string& text, const Variables& vars = {{"in", "x"}}) {
    try {
        load(text, vars);
    } catch (const GraphError& e) {
        return e.what();
    }
    FAIL("graph loaded without error:\n" << text);
    return {};
}

std::vector<std::string> ids(const GraphSpec& g, const std::vector<std::size_t>& order) {
    std::vector<std::string> out;
    for (std::size_t i : order) out.push_back(g.nodes[i].id);
    return out;
}

using Strings = std::vector<std::string>;

} // namespace

TEST_CASE("a valid graph loads with its inputs, given and default params, settings and places",
          "[engine][graph_yaml]") {
    GraphSpec g = load(R"(# read -> half -> write
settings: { memory: 64MiB, threads: 2, work: /tmp/w, tile_rows: 7, tile_bytes: 4096 }
nodes:
  - { id: read, op: src, params: { path: scan.pfm } }
  - { id: half, op: half, inputs: [read], params: { step: 3 } }
  - id: write
    op: sink
    inputs: half
    params:
      path: out.pfm
)");
    CHECK(g.file == "g.yaml");
    CHECK(g.settings.memoryBytes == std::optional<std::uint64_t>(64u << 20));
    CHECK(g.settings.threads == std::optional<int>(2));
    CHECK(g.settings.workDir == std::optional<std::string>("/tmp/w"));
    CHECK(g.settings.tileRows == std::optional<int>(7));
    CHECK(g.settings.tileBytes == std::optional<std::uint64_t>(4096));

    REQUIRE(g.nodes.size() == 3);
    const NodeSpec& read = g.nodes[0];
    CHECK(read.op == "src");
    CHECK(read.inputs.empty());
    CHECK(read.params.getString("path") == "scan.pfm");
    CHECK(read.params.getString("pattern") == "ramp"); // default filled in
    CHECK(read.where.str() == "g.yaml:4:11");
    CHECK(read.opWhere.str() == "g.yaml:4:21");
    CHECK(read.paramWhere.at("path").str() == "g.yaml:4:42");
    CHECK(read.paramWhere.count("pattern") == 0);

    const NodeSpec& half = g.nodes[1];
    CHECK(half.inputs == Strings{"read"});
    CHECK(half.inputWhere.at(0).str() == "g.yaml:5:36");
    CHECK(half.params.getInt("step") == 3);

    const NodeSpec& write = g.nodes[2];
    CHECK(write.inputs == Strings{"half"}); // a single id is a list of one
    CHECK(write.where.str() == "g.yaml:6:9");
    CHECK(write.params.getString("path") == "out.pfm");
    CHECK(g.findNode("write") == &write);
    CHECK(g.findNode("nope") == nullptr);
}

TEST_CASE("a graph without settings or sinks is valid and leaves settings unset",
          "[engine][graph_yaml]") {
    GraphSpec g = load("nodes:\n  - { id: a, op: src, params: { path: p } }\n"
                       "  - { id: b, op: half, inputs: [a], params: {} }\n");
    CHECK_FALSE(g.settings.memoryBytes);
    CHECK_FALSE(g.settings.threads);
    CHECK_FALSE(g.settings.workDir);
    CHECK(g.nodes[1].params.getInt("step") == 2);
}

TEST_CASE("every parameter type is read from YAML scalars, quoted or not", "[engine][graph_yaml]") {
    GraphSpec g = load(R"(nodes:
  - { id: a, op: src, params: { path: "7", pattern: noise } }
  - { id: b, op: affine, inputs: a, params: { matrix: [1, -2.5, 3e2, "+4"], scale: 2 } }
  - { id: c, op: cache, inputs: b, params: { budget: 64MiB, verbose: True, tags: b } }
  - { id: d, op: cache, inputs: c, params: { budget: "8192", verbose: false, tags: [a, c] } }
  - { id: e, op: half, inputs: d, params: { step: "5" } }
)");
    CHECK(g.nodes[0].params.getString("path") == "7");
    CHECK(g.nodes[0].params.getString("pattern") == "noise");
    CHECK(g.nodes[1].params.getDoubleList("matrix") == std::vector<double>{1, -2.5, 300, 4});
    CHECK(g.nodes[1].params.getDouble("scale") == 2.0); // an integer is a fine number
    CHECK(g.nodes[2].params.getSize("budget") == 64u << 20);
    CHECK(g.nodes[2].params.getBool("verbose"));
    CHECK(g.nodes[2].params.getStringList("tags") == Strings{"b"});
    CHECK(g.nodes[3].params.getSize("budget") == 8192);
    CHECK_FALSE(g.nodes[3].params.getBool("verbose"));
    CHECK(g.nodes[3].params.getStringList("tags") == Strings{"a", "c"});
    CHECK(g.nodes[4].params.getInt("step") == 5);
}

TEST_CASE("variables are substituted in params and settings, and $$ is a literal dollar",
          "[engine][graph_yaml]") {
    GraphSpec g = load(R"(settings: { work: "${dir}/work", memory: "${mem}" }
nodes:
  - { id: a, op: src, params: { path: "${dir}/${in}.pfm" } }
  - { id: b, op: half, inputs: [a], params: { step: "${k}" } }
  - { id: c, op: sink, inputs: [b], params: { path: "cost$$5 $x ${in}$" } }
)",
                       {{"in", "scan"}, {"dir", "/data"}, {"k", "4"}, {"mem", "2GiB"}});
    CHECK(g.settings.workDir == std::optional<std::string>("/data/work"));
    CHECK(g.settings.memoryBytes == std::optional<std::uint64_t>(2ull << 30));
    CHECK(g.nodes[0].params.getString("path") == "/data/scan.pfm");
    CHECK(g.nodes[1].params.getInt("step") == 4);
    CHECK(g.nodes[2].params.getString("path") == "cost$5 $x scan$");
}

TEST_CASE("a variable's value is not scanned again for references", "[engine][graph_yaml]") {
    GraphSpec g = load("nodes:\n  - { id: a, op: src, params: { path: \"${in}\" } }\n",
                       {{"in", "${nope}$$"}});
    CHECK(g.nodes[0].params.getString("path") == "${nope}$$");
}

TEST_CASE("a graph's variables give defaults that --var values override",
          "[engine][graph_yaml]") {
    const std::string text = R"(variables: { in: "default", k: 3 }
nodes:
  - { id: a, op: src, params: { path: "${in}" } }
  - { id: b, op: half, inputs: [a], params: { step: "${k}" } }
)";
    GraphSpec defaults = load(text, {});
    CHECK(defaults.nodes[0].params.getString("path") == "default");
    CHECK(defaults.nodes[1].params.getInt("step") == 3);
    GraphSpec given = load(text, {{"in", "given"}});
    CHECK(given.nodes[0].params.getString("path") == "given");
    CHECK(loadError("variables: [a]\nnodes:\n  - { id: a, op: src, params: { path: x } }\n", {}) ==
          "g.yaml:1:12: 'variables' must be a map of NAME: default value, got a list");
    CHECK(loadError("variables: { a-b: 1 }\nnodes:\n  - { id: a, op: src, params: { path: x } }\n",
                    {}) == "g.yaml:1:14: variables: bad variable name 'a-b' (names are letters, "
                           "digits and '_')");
}

TEST_CASE("an undefined variable names the defined ones and how to pass it",
          "[engine][graph_yaml]") {
    std::string error = loadError("nodes:\n  - { id: a, op: src, params: { path: \"${ot}\" } }\n",
                                  {{"out", "o"}, {"in", "i"}});
    CHECK(error == "g.yaml:2:39: node 'a': parameter 'path' of op 'src': undefined variable 'ot' "
                   "(did you mean 'out'? defined: in, out); pass it with --var ot=VALUE");
}

TEST_CASE("topological order puts inputs first and keeps file order among ready nodes",
          "[engine][graph]") {
    GraphSpec g = load(R"(nodes:
  - { id: out, op: sink, inputs: [m], params: { path: o } }
  - { id: m, op: merge, inputs: [h2, h1] }
  - { id: s2, op: src, params: { path: b } }
  - { id: h1, op: half, inputs: [s1] }
  - { id: s1, op: src, params: { path: a } }
  - { id: h2, op: half, inputs: [s2] }
)");
    CHECK(ids(g, g.topologicalOrder()) == Strings{"s2", "s1", "h1", "h2", "m", "out"});
}

TEST_CASE("topological order leaves out nodes on or behind a cycle", "[engine][graph]") {
    GraphSpec g;
    for (auto [id, input] : {std::pair{"s", ""}, {"a", "b"}, {"b", "a"}, {"c", "a"}}) {
        NodeSpec n;
        n.id = id;
        if (*input) n.inputs = {input};
        g.nodes.push_back(n);
    }
    CHECK(ids(g, g.topologicalOrder()) == Strings{"s"});
}

TEST_CASE("loading constructs each operator once so it can reject its parameters",
          "[engine][graph_yaml]") {
    Capped::constructed = 0;
    load("nodes:\n  - { id: a, op: src, params: { path: p } }\n"
         "  - { id: b, op: capped, inputs: a, params: { step: 100 } }\n"
         "  - { id: c, op: capped, inputs: b }\n");
    CHECK(Capped::constructed == 2);
}

TEST_CASE("a cycle is reported in the direction data flows, from its earliest node",
          "[engine][graph]") {
    std::string error = loadError(R"(nodes:
  - { id: s, op: src, params: { path: p } }
  - { id: d, op: half, inputs: [c] }
  - { id: a, op: half, inputs: [d] }
  - { id: b, op: merge, inputs: [s, a] }
  - { id: c, op: half, inputs: [b] }
)");
    CHECK(error == "g.yaml:3:11: cycle: d -> a -> b -> c -> d (a node cannot depend on its own "
                   "output)");
}

TEST_CASE("validateGraph checks code-built graphs and points at the node without locations",
          "[engine][graph]") {
    GraphSpec g;
    g.file = "built";
    NodeSpec a;
    a.id = "a";
    a.op = "src";
    a.where = {"built", 0, 0};
    g.nodes.push_back(a);
    SECTION("a missing parameter") {
        CHECK_THROWS_WITH(validateGraph(g, testRegistry()),
                          "built: node 'a': missing required parameter 'path' (string: test "
                          "parameter) of op 'src'");
    }
    SECTION("a parameter of another type") {
        g.nodes[0].params.set("path", intValue(3));
        g.nodes[0].params.set("pattern", std::string("ramp"));
        CHECK_THROWS_WITH(validateGraph(g, testRegistry()),
                          "built: node 'a': parameter 'path' of op 'src' must be a string, got an "
                          "integer");
    }
    SECTION("a string outside its choices") {
        g.nodes[0].params.set("path", std::string("p"));
        g.nodes[0].params.set("pattern", std::string("rmap"));
        CHECK_THROWS_WITH(validateGraph(g, testRegistry()),
                          "built: node 'a': parameter 'pattern' of op 'src' must be one of its "
                          "choices, got 'rmap' (did you mean 'ramp'? choices: ramp, noise)");
    }
    SECTION("a parameter the op does not declare") {
        g.nodes[0].params.set("path", std::string("p"));
        g.nodes[0].params.set("pattern", std::string("ramp"));
        g.nodes[0].params.set("paths", std::string("q"));
        CHECK_THROWS_WITH(validateGraph(g, testRegistry()),
                          "built: node 'a': unknown parameter 'paths' for op 'src' (did you mean "
                          "'path'? known: path, pattern)");
    }
    SECTION("a complete node passes") {
        g.nodes[0].params.set("path", std::string("p"));
        g.nodes[0].params.set("pattern", std::string("noise"));
        CHECK_NOTHROW(validateGraph(g, testRegistry()));
    }
}

TEST_CASE("a missing graph file is a GraphError naming the path", "[engine][graph_yaml]") {
    test::TempDir dir("graph_yaml");
    std::string path = (dir / "absent.yaml").string();
    CHECK_THROWS_WITH(loadGraphFile(path, {}, testRegistry()),
                      path + ": cannot open graph file: No such file or directory");
    CHECK_THROWS_AS(loadGraphFile(dir.path().string(), {}, testRegistry()), GraphError);
}

TEST_CASE("config/defaults.yaml holds the documented defaults", "[engine][graph_yaml]") {
    RunSettings s = loadSettingsFile(RANGEFLOW_TEST_DATA "/../config/defaults.yaml");
    CHECK(s.memoryBytes == std::optional<std::uint64_t>(1ull << 30));
    CHECK_FALSE(s.threads); // all cores
    CHECK(s.workDir == std::optional<std::string>("rangeflow-work"));
    CHECK(s.tileBytes == std::optional<std::uint64_t>(4u << 20));
    CHECK_FALSE(s.tileRows);
}

TEST_CASE("a settings file rejects unknown keys and bad values at their place",
          "[engine][graph_yaml]") {
    test::TempDir dir("graph_yaml");
    std::string path = (dir / "defaults.yaml").string();
    auto errorFor = [&](const std::string& text) -> std::string {
        test::writeFileBytes(path, text);
        try {
            loadSettingsFile(path);
        } catch (const GraphError& e) {
            return e.what();
        }
        return "no error";
    };
    CHECK(errorFor("memory: 1GiB\nthread: 2\n") ==
          path + ":2:1: unknown key 'thread' (did you mean 'threads'? valid keys: memory, threads, "
                 "work, tile_rows, tile_bytes)");
    CHECK(errorFor("threads: 0\n") ==
          path + ":1:10: threads must be an integer between 1 and 2147483647, got '0'");
    CHECK(errorFor("work: ${home}/w\n") ==
          path + ":1:7: work: undefined variable 'home' (defined: none); pass it with --var "
                 "home=VALUE");
    CHECK(errorFor("- memory\n") == path + ":1:1: settings must be a map with keys: memory, "
                                           "threads, work, tile_rows, tile_bytes, got a list");
    test::writeFileBytes(path, "# nothing set\n");
    CHECK_FALSE(loadSettingsFile(path).memoryBytes);
}

TEST_CASE("suggestName offers the nearest known name within two edits", "[engine][graph]") {
    CHECK(suggestName("stpe", {"step"}) == "(did you mean 'step'? known: step)");
    CHECK(suggestName("sizes", {"size", "sizes2"}) == "(did you mean 'size'? known: size, sizes2)");
    CHECK(suggestName("zzzz", {"step", "path"}) == "(known: step, path)");
    CHECK(suggestName("x", {"y", "in"}, "nodes") == "(nodes: y, in)"); // too short to guess
    CHECK(suggestName("a", {}, "defined") == "(defined: none)");
}

TEST_CASE("node ids are letters, digits, '_' and '-', starting with a letter or '_'",
          "[engine][graph]") {
    CHECK(isValidNodeId("read"));
    CHECK(isValidNodeId("_x-2_b"));
    CHECK_FALSE(isValidNodeId(""));
    CHECK_FALSE(isValidNodeId("2x"));
    CHECK_FALSE(isValidNodeId("-x"));
    CHECK_FALSE(isValidNodeId("a b"));
    CHECK_FALSE(isValidNodeId("a.b"));
}

namespace {

struct BadCase {
    std::string position; // "LINE:COL"
    std::string substring;
};

// First line: "# expect: LINE:COL: substring".
BadCase readExpectation(const std::filesystem::path& file) {
    std::ifstream in(file);
    std::string line;
    std::getline(in, line);
    const std::string tag = "# expect: ";
    if (line.rfind(tag, 0) != 0)
        FAIL(file.string() << ": first line must be '# expect: LINE:COL: text'");
    std::string rest = line.substr(tag.size());
    std::size_t lineEnd = rest.find(':');
    std::size_t colEnd = lineEnd == std::string::npos ? lineEnd : rest.find(": ", lineEnd + 1);
    if (colEnd == std::string::npos) FAIL(file.string() << ": expect line has no LINE:COL: part");
    return {rest.substr(0, colEnd), rest.substr(colEnd + 2)};
}

} // namespace

TEST_CASE("every graph in tests/graphs/bad fails at its expected place with its expected message",
          "[engine][graph_yaml]") {
    std::vector<std::filesystem::path> files;
    for (const auto& entry : std::filesystem::directory_iterator(RANGEFLOW_TEST_DATA "/graphs/bad"))
        if (entry.path().extension() == ".yaml") files.push_back(entry.path());
    std::sort(files.begin(), files.end());
    REQUIRE(files.size() >= 19);
    for (const auto& file : files) {
        DYNAMIC_SECTION(file.filename().string()) {
            BadCase expected = readExpectation(file);
            std::string error;
            try {
                loadGraphFile(file.string(), {{"in", "x"}}, testRegistry());
                FAIL("loaded without error");
            } catch (const GraphError& e) {
                error = e.what();
            }
            INFO(error);
            CHECK(error.rfind(file.string() + ":" + expected.position + ": ", 0) == 0);
            CHECK(error.find(expected.substring) != std::string::npos);
        }
    }
}

TEST_CASE("an input names an output port with node.port, and the node alone means its first port",
          "[engine][graph_yaml][ports]") {
    GraphSpec g = load(R"(nodes:
  - { id: read, op: src, params: { path: "${in}" } }
  - { id: edge, op: edger, inputs: [read] }
  - { id: mesh, op: mesher, inputs: [edge.edges] }
  - { id: again, op: half, inputs: [edge.out] }
  - { id: write, op: sink, inputs: [edge], params: { path: o } }
)");
    const NodeSpec& mesh = *g.findNode("mesh");
    CHECK(mesh.inputs == Strings{"edge"});
    CHECK(mesh.inputPorts == Strings{"edges"});
    CHECK(inputRefOf(mesh, 0) == "edge.edges");
    CHECK(g.findNode("write")->inputPorts == Strings{""});
    CHECK(inputRefOf(*g.findNode("write"), 0) == "edge");
    const OperatorSpec edger = Edger::spec();
    CHECK(outputPortIndex(edger, "") == 0);
    CHECK(outputPortIndex(edger, "out") == 0);
    CHECK(outputPortIndex(edger, "edges") == 1);
    CHECK(outputPortIndex(edger, "edgs") == 2);
    CHECK(ids(g, g.topologicalOrder()) == Strings{"read", "edge", "mesh", "again", "write"});
}

TEST_CASE("lists and maps nested past the limit are a graph error at the first one too deep",
          "[engine][graph_yaml]") {
    // Issue 15: deep nesting reached yaml-cpp's own recursion guard, whose message is "bad file"
    // at the end of the text; with a stack smaller than the guard assumes, a crash.
    const int depth = GENERATE(kMaxYamlNesting + 1, 600, 100000);
    // Level 1 is the top map and level 2 the list at column 8, so the first list too deep
    // (level kMaxYamlNesting + 1) opens at column 8 + kMaxYamlNesting - 1.
    const std::string flow = "nodes: " + std::string(std::size_t(depth), '[') +
                             std::string(std::size_t(depth), ']') + "\n";
    CHECK(loadError(flow) ==
          "g.yaml:1:" + std::to_string(8 + kMaxYamlNesting - 1) + ": this list is nested " +
              std::to_string(kMaxYamlNesting + 1) + " levels deep; at most " +
              std::to_string(kMaxYamlNesting) +
              " are accepted (a graph needs 5: top level, nodes, node, params, list). Is a "
              "bracket or an indentation wrong?");

    std::string block = "nodes:\n";
    for (int level = 0; level < std::min(depth, 200); ++level)
        block += std::string(std::size_t(2 * level), ' ') + "- k:\n";
    CHECK_THAT(loadError(block), Catch::StartsWith("g.yaml:") &&
                                     Catch::Contains("is nested 33 levels deep; at most 32"));

    test::TempDir dir("graph_yaml");
    const std::string path = (dir / "deep.yaml").string();
    test::writeFileBytes(path, flow);
    CHECK_THROWS_WITH(loadSettingsFile(path), Catch::StartsWith(path + ":1:") &&
                                                  Catch::Contains("levels deep"));
}

TEST_CASE("a graph text over the size limit is refused naming the file", "[engine][graph_yaml]") {
    const std::string big(kMaxYamlBytes + 1, '#');
    CHECK(loadError(big) == "g.yaml: the file is " + std::to_string(kMaxYamlBytes + 1) +
                                " bytes; at most " + std::to_string(kMaxYamlBytes) +
                                " are read (a graph or settings file is a few KiB; is this the "
                                "right file?)");
    test::TempDir dir("graph_yaml");
    const std::string path = (dir / "big.yaml").string();
    test::writeFileBytes(path, big);
    CHECK_THROWS_WITH(loadGraphFile(path, {}, testRegistry()),
                      path + ": the file is " + std::to_string(kMaxYamlBytes + 1) + " bytes; at "
                             "most " + std::to_string(kMaxYamlBytes) + " are read (a graph or "
                             "settings file is a few KiB; is this the right file?)");
}
