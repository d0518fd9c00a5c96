/// @file
/// @brief Relief spilling and the message of a run that is stuck.
#include "engine/memory_relief.h"

#include "engine/params.h"

#include <cstdint>

namespace rf {

namespace {

/// The head, and for halo operators the bands below it that its halo reads.
std::size_t neededFront(const StreamState& st) {
    if (st.queue->isEmpty()) return 0;
    std::size_t needed = 1;
    if (st.haloRows > 0) {
        int rows = 0;
        for (std::size_t i = 1; i < st.queue->size() && rows < st.haloRows; ++i, ++needed)
            rows += st.queue->at(i).rows;
    }
    return needed;
}

/// "X for N live stream states", for messages about the budget.
std::string bookkeepingText(const std::vector<NodeRuntime>& nodes) {
    std::uint64_t states = 0;
    for (const auto& n : nodes) states += n.streams->size();
    return formatBytes(states * kStreamStateBytes) + " for " + std::to_string(states) +
           " live stream states";
}

} // namespace

ReliefSpill reliefSpill(std::vector<NodeRuntime>& nodes, const std::vector<std::size_t>& serveOrder,
                        const std::vector<SpillingHoldBuffer*>& holds) {
    // The buffer with the most spillable bytes gives up its newest chunk: it is needed last.
    EdgeBuffer* queue = nullptr;
    std::size_t keepFront = 0;
    SpillingHoldBuffer* hold = nullptr;
    std::uint64_t most = 0;
    auto consider = [&](StreamState& st, std::size_t keep) {
        const std::uint64_t bytes = st.queue->spillableBytes(keep);
        if (bytes > most) {
            most = bytes;
            queue = st.queue.get();
            keepFront = keep;
        }
    };
    for (auto& n : nodes)
        for (std::uint32_t s : n.openStreams) {
            StreamState& st = n.streams->at(s);
            if (st.isGroup) {
                // Members past the current one are read later, whole: nothing of theirs is needed.
                for (std::size_t k = st.memberCursor; k < st.members.size(); ++k)
                    consider(n.streams->at(st.members[k]), k == st.memberCursor ? 1 : 0);
            } else if (st.queue) {
                const bool waitsForGroups = n.gather != Gather::PerStream;
                consider(st, waitsForGroups ? 0 : neededFront(st));
            }
        }
    for (SpillingHoldBuffer* h : holds) {
        std::uint64_t bytes = h->inMemoryBytes();
        if (bytes > most) {
            most = bytes;
            hold = h;
            queue = nullptr;
        }
    }
    ReliefSpill relief;
    if (hold) {
        relief.hasSpilled = hold->spillNewest() > 0;
        return relief;
    }
    if (queue) {
        relief.hasSpilled = queue->spillNewest(keepFront) > 0;
        return relief;
    }
    // Every queue holds only what its next job needs, and none of those jobs fits. The first
    // stream dispatch tries keeps its share; the others give up theirs, to be read back later,
    // so that one job at a time still runs in a budget too small for all of them at once.
    const StreamState* preferred = nullptr;
    StreamAt preferredAt;
    for (std::size_t i : serveOrder) {
        NodeRuntime& n = nodes[i];
        for (std::uint32_t s : n.openStreams) {
            StreamState& st = n.streams->at(s);
            if (st.isGroup && st.memberCursor < st.members.size())
                preferred = &n.streams->at(st.members[st.memberCursor]);
            else if (st.queue && !st.queue->isEmpty() && n.gather == Gather::PerStream)
                preferred = &st;
            if (preferred) {
                preferredAt = {i, s};
                break;
            }
        }
        if (preferred) break;
    }
    for (auto& n : nodes)
        for (std::uint32_t s : n.openStreams) {
            StreamState& st = n.streams->at(s);
            if (!st.isGroup && st.queue && &st != preferred) consider(st, 0);
        }
    if (!queue || queue->spillNewest(0) == 0) return relief;
    // Until the preferred stream's job starts, nothing else may read its chunks back: that
    // would undo what was just spilled for it, again and again.
    relief.hasSpilled = true;
    relief.isForOneStream = true;
    if (preferred) relief.servedAlone = preferredAt;
    return relief;
}

std::string deadlockMessage(const std::vector<NodeRuntime>& nodes,
                            const std::vector<std::size_t>& serveOrder, const MemoryBudget& budget) {
    for (std::size_t i : serveOrder) {
        const NodeRuntime& n = nodes[i];
        std::string message;
        n.streams->forEach([&](std::uint32_t, const StreamState& st) {
            if (!message.empty() || !st.isActive || st.isClosed) return;
            if (n.isSource && !st.isExhausted)
                message = nodeLabel(*n.spec) + ": memory budget too small: one chunk needs " +
                          formatBytes(st.chunkBound) + " but sources may only fill " +
                          formatBytes(budget.ceiling(ReservePriority::Source)) + " of the " +
                          formatBytes(budget.limit()) + " accounted budget (" +
                          formatBytes(budget.used()) + " in use, of which " +
                          bookkeepingText(nodes) +
                          "); raise --memory or lower tile_rows / tile_bytes";
            else if (!n.isSource && st.queue && !st.queue->isEmpty())
                message = nodeLabel(*n.spec) + ": memory budget too small: a " +
                          formatBytes(st.queue->front().bytes) +
                          " chunk and its working memory do not fit in the " +
                          formatBytes(budget.limit()) + " accounted budget (" +
                          formatBytes(budget.used()) + " in use, of which " +
                          bookkeepingText(nodes) +
                          "); raise --memory or lower tile_rows / tile_bytes";
        });
        if (!message.empty()) return message;
    }
    return "internal error: no job can run but the graph has not finished";
}

} // namespace rf
