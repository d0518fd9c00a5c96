/// @file
/// @brief The graph fuzz targets' operators: specs only, and operators that do nothing (a
/// graph is loaded and validated, never run).
#include "tests/fuzz/fuzz_registry.h"

#include "engine/errors.h"

#include <stdexcept>

namespace rf::fuzz {

namespace {

class Idle final : public Operator {
public:
    void process(const Chunk&, Emitter&) override {}
};

class IdleSource final : public Source {
public:
    std::vector<StreamInfo> discover(Context&) override { return {}; }
    std::size_t chunkBytesBound(const StreamInfo&, Context&) const override { return 0; }
    std::unique_ptr<StreamProducer> openStream(const StreamInfo&, Context&) override {
        throw std::logic_error("fuzz source has no streams");
    }
};

OperatorSpec spec(std::string_view op, std::vector<PortSpec> inputs, std::vector<PortSpec> outputs,
                  std::vector<ParamSpec> params) {
    OperatorSpec s;
    s.op = op;
    s.summary = "fuzz op";
    s.inputs = std::move(inputs);
    s.outputs = std::move(outputs);
    s.params = std::move(params);
    return s;
}

void addOperator(Registry& registry, OperatorSpec s) {
    OperatorEntry entry{std::move(s), {}, {}};
    if (entry.spec.inputs.empty())
        entry.makeSource = [](const Params&) { return std::make_unique<IdleSource>(); };
    else
        entry.makeOperator = [](const Params&) { return std::make_unique<Idle>(); };
    registry.addEntry(std::move(entry));
}

} // namespace

const Registry& fuzzRegistry() {
    static const Registry registry = [] {
        Registry r;
        const std::vector<PortSpec> tileIn = {{"in", "tile"}}, tileOut = {{"out", "tile"}};
        addOperator(r, spec("src", {}, tileOut,
                            {paramSpec("path", ParamType::String, std::nullopt, "", "input"),
                             paramSpec("pattern", ParamType::String, std::string("ramp"), "",
                                       "pattern", std::nullopt, std::nullopt, {"ramp", "noise"})}));
        addOperator(r, spec("half", tileIn, tileOut,
                            {paramSpec("step", ParamType::Int, std::int64_t{2}, "", "step", 1.0,
                                       100.0)}));
        addOperator(r, spec("affine", tileIn, tileOut,
                            {paramSpec("matrix", ParamType::DoubleList, std::nullopt, "", "m"),
                             paramSpec("scale", ParamType::Double, 1.0, "", "s", 0.0, 10.0)}));
        addOperator(r, spec("cache", tileIn, tileOut,
                            {paramSpec("budget", ParamType::Size, std::int64_t{1 << 20}, "bytes",
                                       "budget", 4096.0),
                             paramSpec("verbose", ParamType::Bool, false, "", "verbose"),
                             paramSpec("tags", ParamType::StringList, std::vector<std::string>{},
                                       "", "tags", std::nullopt, std::nullopt, {"a", "b", "c"})}));
        addOperator(r, spec("merge", {{"a", "tile"}, {"b", "tile"}}, tileOut, {}));
        addOperator(r, spec("edger", tileIn, {{"out", "tile"}, {"edges", "mesh"}}, {}));
        OperatorSpec sink = spec("sink", tileIn, {},
                                 {paramSpec("path", ParamType::String, std::nullopt, "", "out")});
        sink.concurrency = Concurrency::Serial;
        addOperator(r, std::move(sink));
        return r;
    }();
    return registry;
}

} // namespace rf::fuzz
