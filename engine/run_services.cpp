/// @file
/// @brief RunServices: node contexts, hold buffers, run-end finishers.
#include "engine/run_services.h"

#include <algorithm>

#include <oneapi/tbb/blocked_range.h>
#include <oneapi/tbb/info.h>
#include <oneapi/tbb/parallel_for.h>
#include <oneapi/tbb/task_arena.h>

namespace rf {

class RunServices::NodeContext final : public Context {
public:
    NodeContext(RunServices& services, std::size_t node)
        : mServices(services), mNode(node), mId(services.mNodes[node].spec->id) {}
    const std::string& nodeId() const override { return mId; }
    int tileRows() const override { return mServices.mOptions.tileRows; }
    std::size_t tileBytesTarget() const override { return mServices.mOptions.tileBytes; }
    const std::filesystem::path& workDir() const override { return mServices.mOptions.workDir; }
    std::unique_ptr<HoldBuffer> makeHoldBuffer() override { return mServices.makeHoldBuffer(mNode); }
    std::uint64_t budgetBytes() const override { return mServices.mBudget.limit(); }
    bool isOutputConnected(std::size_t port) const override {
        const auto& ports = mServices.mNodes[mNode].connectedPorts;
        return port < ports.size() && ports[port];
    }
    void atRunEnd(const std::string& key, std::function<void()> finish) override {
        mServices.atRunEnd(mNode, key, std::move(finish));
    }
    int workers() const override {
        return mServices.mOptions.threads > 0 ? mServices.mOptions.threads
                                              : tbb::info::default_concurrency();
    }
    void forEachIndex(std::size_t count, const std::function<void(std::size_t)>& body) override {
        // Called from a job, so inside the run's arena: its threads take part, and no more
        // than it has. Isolated, so a thread waiting here runs only these bodies, not another
        // job that would hold it (and this job's reservation) for longer.
        tbb::this_task_arena::isolate([&] {
            tbb::parallel_for(tbb::blocked_range<std::size_t>(0, count, 1),
                              [&](const tbb::blocked_range<std::size_t>& range) {
                                  for (std::size_t k = range.begin(); k != range.end(); ++k)
                                      body(k);
                              },
                              tbb::simple_partitioner());
        });
    }

    void reportSteps(std::uint64_t done, std::uint64_t planned, const char* name) override {
        NodeMetrics& metrics = *mServices.mNodes[mNode].metrics;
        metrics.stepsName = name;
        metrics.stepsPlanned = planned;
        // Bodies on other threads may report out of order: the display keeps the largest.
        std::uint64_t shown = metrics.stepsDone.load();
        while (done > shown && !metrics.stepsDone.compare_exchange_weak(shown, done)) {
        }
    }

private:
    RunServices& mServices;
    std::size_t mNode;
    std::string mId;
};

void RunServices::attachContexts() {
    for (auto& n : mNodes) {
        n.context = std::make_unique<NodeContext>(*this, n.index);
        if (const auto& finish = n.entry->spec.atEveryRunEnd)
            mFinishers.try_emplace(std::string(n.entry->spec.op) + ": every run", n.index,
                                   [finish, work = mOptions.workDir] { finish(work); });
    }
}

void RunServices::runFinishers(RunFailure& failure) {
    std::map<std::string, std::pair<std::size_t, std::function<void()>>> finishers;
    {
        std::lock_guard lock(mLock);
        finishers.swap(mFinishers);
    }
    for (auto& [key, finisher] : finishers) {
        try {
            finisher.second();
        } catch (const std::exception& e) {
            std::lock_guard lock(mLock);
            failure.note(nodeLabel(*mNodes[finisher.first].spec) + ": " + e.what());
        }
    }
}

std::unique_ptr<HoldBuffer> RunServices::makeHoldBuffer(std::size_t node) {
    NodeRuntime& n = mNodes[node];
    auto hold = std::make_unique<SpillingHoldBuffer>(
        mBudget, node, mCodecs, n.spill, n.metrics->spill, [this](SpillingHoldBuffer* gone) {
            std::lock_guard lock(mLock);
            std::erase(mHolds, gone);
        });
    std::lock_guard lock(mLock);
    mHolds.push_back(hold.get());
    return hold;
}

void RunServices::atRunEnd(std::size_t node, const std::string& key, std::function<void()> finish) {
    std::lock_guard lock(mLock);
    mFinishers.try_emplace(key, node, std::move(finish));
}

} // namespace rf
