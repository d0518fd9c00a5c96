/// @file
/// @brief StreamLifecycle: families, pairs, closing and ending streams.
#include "engine/stream_lifecycle.h"

#include <algorithm>

namespace rf {

namespace {

/// n.openStreams is ascending: O(log n) to find.
void forgetOpenStream(NodeRuntime& n, std::uint32_t stream) {
    const auto it = std::lower_bound(n.openStreams.begin(), n.openStreams.end(), stream);
    if (it != n.openStreams.end() && *it == stream) n.openStreams.erase(it);
}

} // namespace

void StreamLifecycle::addSourceStreams(std::uint32_t count) {
    mFamilyOf.resize(count);
    for (std::uint32_t f = 0; f < count; ++f) mFamilyOf[f] = f;
}

std::uint32_t StreamLifecycle::makeStream(std::size_t node, StreamInfo info, std::uint32_t family) {
    const auto id = static_cast<std::uint32_t>(mFamilyOf.size());
    mFamilyOf.push_back(family == kOwnFamily ? id : family);
    StreamState& st = mNodes[node].streams->make(id);
    st.isActive = true;
    st.isOpened = true;
    st.isSubstreamOrigin = true;
    st.outInfo = std::move(info);
    st.outInfo.id = id;
    return id;
}

StreamLifecycle::Substream StreamLifecycle::openSubstream(std::size_t node, std::uint32_t parent,
                                                          std::size_t port, const std::string& name,
                                                          PayloadPtr header) {
    StreamState& origin = mNodes[node].streams->at(parent);
    auto key = std::make_pair(port, name);
    if (auto it = origin.childByName.find(key); it != origin.childByName.end())
        return {it->second, false};
    StreamInfo info;
    info.name = origin.outInfo.name + "/" + name;
    info.header = std::move(header);
    const std::string fullName = info.name;
    const std::uint32_t id = makeStream(node, std::move(info), mFamilyOf[parent]);
    mNodes[node].streams->at(id).port = port;
    origin.childByName.emplace(std::move(key), id);
    origin.children.push_back(id);
    if (isJournaledNode(mNodes[node]))
        if (Unit* unit = unitOf(node, parent)) UnitLedger::noteSubstream(*unit, port, fullName);
    pairOpened(node, id);
    return {id, true};
}

Unit* StreamLifecycle::unitOf(std::size_t node, std::uint32_t stream) {
    const auto it = mUnits.find({node, mFamilyOf[stream]});
    return it == mUnits.end() ? nullptr : &it->second;
}

UnitRole StreamLifecycle::roleOf(std::size_t node, std::uint32_t family) const {
    const auto it = mUnits.find({node, family});
    return it == mUnits.end() ? UnitRole::None : it->second.role;
}

void StreamLifecycle::pairOpened(std::size_t node, std::uint32_t stream) {
    ++mOpenPairs;
    if (Unit* unit = unitOf(node, stream)) ++unit->openPairs;
}

void StreamLifecycle::pairClosed(std::size_t node, std::uint32_t stream) {
    --mOpenPairs;
    Unit* unit = unitOf(node, stream);
    if (!unit || --unit->openPairs != 0) return;
    const bool isRun = unit->role == UnitRole::Run && !unit->isGatherInput;
    const bool isJournaled = isRun && !unit->key.empty() && isJournaledNode(mNodes[node]);
    const bool storesShards = isRun && mNodes[node].feedsShards;
    if (!(isJournaled || storesShards) || mFailure.isAborting()) return;
    // The family's state may end before the unit is journaled (outside the lock).
    if (const StreamState* own = mNodes[node].streams->find(mFamilyOf[stream])) unit->own = own->outInfo;
    mFinishedUnits.emplace_back(node, mFamilyOf[stream]);
}

void StreamLifecycle::close(std::size_t node, std::uint32_t stream) {
    NodeRuntime& n = mNodes[node];
    StreamState& st = n.streams->at(stream);
    st.isClosed = true;
    if (st.isGroup) --n.started;
    n.metrics->streamsDone += 1;
    forgetOpenStream(n, stream);
    for (std::uint32_t child : st.children) close(node, child);
    if ((!st.children.empty() || (n.entry && n.entry->spec.makesSubstreams)) && st.nextOutSeq == 0) {
        // The stream only fed sub-streams: it ends here, and downstream never sees it (their
        // operators would be opened on a header meant for the splitter).
        endBelow(n, stream);
    } else {
        for (std::size_t c : n.consumers) {
            if (mNodes[c].upstreamPort != st.port) {
                endAt(c, stream);  // it takes another port, which this stream is not on
                continue;
            }
            StreamState* consumer = mNodes[c].streams->find(stream);
            if (!consumer || !consumer->isActive || consumer->isReplay) continue;
            StreamState& cs = *consumer;
            if (!cs.hasInInfo) {
                cs.inInfo = st.outInfo;
                cs.hasInInfo = true;
            }
            cs.isUpstreamClosed = true;
            mNodes[c].markReady(stream);
        }
    }
    pairClosed(node, stream);
    n.streams->eraseIfDone(stream);
}

void StreamLifecycle::retireMember(std::size_t node, std::uint32_t member) {
    NodeRuntime& n = mNodes[node];
    n.streams->at(member).isClosed = true;
    pairClosed(node, member);
    n.streams->eraseIfDone(member);
}

void StreamLifecycle::endBelow(const NodeRuntime& n, std::uint32_t stream) {
    for (std::size_t c : n.consumers) endAt(c, stream);
}

void StreamLifecycle::endAt(std::size_t node, std::uint32_t stream) {
    NodeRuntime& cn = mNodes[node];
    StreamState* state = cn.streams->find(stream);
    if (!state || !state->isActive || state->isClosed || state->isReplay) return;
    state->isClosed = true;
    forgetOpenStream(cn, stream);
    pairClosed(node, stream);
    cn.streams->eraseIfDone(stream);
    if (cn.gather == Gather::PerStream) endBelow(cn, stream);
}

} // namespace rf
