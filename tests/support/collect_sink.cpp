/// @file
/// @brief collect_sink and its process-wide store.
#include "tests/support/collect_sink.h"

namespace rf::test {

namespace {
std::mutex gMutex;
std::map<std::string, Collected> gStore;
} // namespace

Collected takeCollected(const std::string& key) {
    std::lock_guard lock(gMutex);
    Collected out = std::move(gStore[key]);
    gStore.erase(key);
    return out;
}

OperatorSpec CollectSink::spec() {
    return {"collect_sink",
            "records every chunk for a test",
            {{"in", "test_block"}},
            {},
            {{"key", ParamType::String, ParamValue{std::string("default")}, "", "store key", {}, {}, {}}},
            Concurrency::Serial};
}

OperatorSpec CollectBandSink::spec() {
    OperatorSpec s = CollectSink::spec();
    s.op = "collect_bands";
    s.inputs = {{"in", "test_band"}};
    return s;
}

CollectSink::CollectSink(const Params& params) : mKey(params.getString("key")) {}

StreamInfo CollectSink::open(const StreamInfo& in, Context&) {
    mStream = in.id;
    std::lock_guard lock(gMutex);
    gStore[mKey].streamNames[in.id] = in.name;
    return in;
}

void CollectSink::process(const Chunk& in, Emitter&) {
    std::vector<std::byte> bytes;
    in.payload->serialize(bytes);
    std::lock_guard lock(gMutex);
    gStore[mKey].byStream[in.stream].push_back(std::move(bytes));
}

void CollectSink::close(Emitter&) {
    std::lock_guard lock(gMutex);
    gStore[mKey].closes[mStream] += 1;
}

} // namespace rf::test
