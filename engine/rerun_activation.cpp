/// @file
/// @brief RerunActivation: roles recorded, streams activated and replays set up where the plan
/// says.
#include "engine/rerun_activation.h"

#include "engine/errors.h"

#include <algorithm>

namespace rf {

void RerunActivation::planScans(const std::vector<std::size_t>& topologicalOrder) {
    // A node that reads its members from checkpoints holds no stream until its groups form: the
    // run is not over before that.
    for (const auto& n : mNodes)
        if (n.shards) mLifecycle.holdOpen();
    std::vector<RerunPlan::SourceUnit> scans;
    for (std::size_t i : topologicalOrder)
        for (std::uint32_t s : mNodes[i].discovered) {
            const StreamInfo& info = mNodes[i].streams->at(s).outInfo;
            scans.push_back({i, info.name, mPlan.sourceKey(i, info.name, info.sourceIdentity)});
        }
    mPlan.predictFromJournal(scans);
    std::size_t next = 0;
    for (std::size_t i : topologicalOrder) {
        NodeRuntime& n = mNodes[i];
        if (!n.isSource) continue;
        for (std::uint32_t s : n.discovered) {
            StreamState& st = n.streams->at(s);
            const std::string& key = scans[next++].key;
            const UnitDecision decision = mPlan.decide(i, key, st.outInfo.name);
            if (decision.roles.at(i) == UnitRole::Run) {
                st.isActive = true;
                st.isOpened = true;
                n.metrics->expectedChunks += st.outInfo.expectedChunks;
                n.openStreams.push_back(s);
                n.markReady(s);
            } else {
                ++mReused;
                n.metrics->streamsDone += 1;
            }
            applyDecision(i, s, st.outInfo.name, decision);
            if (st.isActive)
                mLifecycle.pairOpened(i, s);
            else
                n.streams->erase(s);  // not read at all: nothing of it is needed
        }
    }
}

void RerunActivation::applyDecision(std::size_t top, std::uint32_t family, const std::string& name,
                                    const UnitDecision& decision) {
    // A unit replayed only for gathering nodes that read its shards from its checkpoint is not
    // replayed at all: they read what they need there, voxel by voxel.
    const auto isReplayNeeded = [&](std::size_t node) {
        for (std::size_t c : mNodes[node].consumers) {
            if (mNodes[c].shards) continue;
            const auto r = decision.roles.find(c);
            if (r != decision.roles.end() && r->second == UnitRole::Run) return true;
        }
        return false;
    };
    for (const auto& [node, decided] : decision.roles) {
        const bool hasShardsBelow = decided == UnitRole::Replay && mNodes[node].feedsShards;
        const UnitRole role = hasShardsBelow && !isReplayNeeded(node) ? UnitRole::None : decided;
        Unit& unit = mLifecycle.units()[{node, family}];
        unit.name = name;
        unit.role = role;
        unit.isGatherInput = node != top && mNodes[node].gather != Gather::PerStream;
        if (const auto k = decision.keys.find(node); k != decision.keys.end()) unit.key = k->second;
        if (role == UnitRole::Replay) mReplayedUnits += 1;
        if (role == UnitRole::None && !unit.isGatherInput) mSkippedUnits += 1;
        if (!mNodes[node].feedsShards) continue;
        if (role == UnitRole::Run) {
            for (std::size_t c : mNodes[node].consumers)
                if (mNodes[c].shards) ++mNodes[c].awaitedCheckpoints;
        } else if (hasShardsBelow) {
            // Its shards are where the journal says: the gathering nodes below read them there.
            const UnitRecord& checkpoint = mPlan.intactRecord(unit.key)->at("checkpoint");
            const std::filesystem::path path = checkpoint.value("path", std::string());
            // A per-group part forms its own groups only: the other parts' entries are not read.
            const PartScope* part = mPlan.part();
            WantsBucket wants;
            if (part && part->part().phase == PartPhase::Groups)
                wants = [&](std::uint32_t bucket) {
                    for (std::size_t c : mNodes[node].consumers)
                        if (mNodes[c].shards && part->holdsBucket(c, bucket)) return true;
                    return false;
                };
            std::uint64_t indexBytes = 0;
            const CheckpointIndex index = readShardIndex(path, mCodecs, wants, indexBytes);
            for (std::size_t c : mNodes[node].consumers)
                if (mNodes[c].shards)
                    mNodes[c].metrics->addCounter("shard_index_bytes_read", indexBytes);
            registerShards(node,
                           {path, unit.name, unit.key,
                            checkpoint.value("max_chunk_bytes", std::uint64_t{0})},
                           index, false);
        }
    }
    // Even when the top does not run, the nodes below it that replay a checkpoint start there.
    activateBelow(top, family);
}

void RerunActivation::replayFromCheckpoint(NodeRuntime& n, std::uint32_t family) {
    const Unit& unit = mLifecycle.units().at({n.index, family});
    const UnitRecord& checkpoint = mPlan.intactRecord(unit.key)->at("checkpoint");
    StreamState& st = n.streams->at(family);
    st.isReplay = true;
    st.isOpened = true;
    st.isUpstreamClosed = true;
    st.replayPath = checkpoint.value("path", std::string());
    st.chunkBound = std::max<std::uint64_t>(1, checkpoint.value("max_chunk_bytes", std::uint64_t{0}));
    st.outInfo.id = family;
    st.outInfo.name = unit.name;
    n.metrics->addCounter("units_replayed", 1);
}

void RerunActivation::activateBelow(std::size_t node, std::uint32_t stream) {
    const std::uint32_t family = mLifecycle.familyOf(stream);
    // A stream that only passes a node (its state there ended, or it was never made) is on the
    // first port: only sub-streams leave on later ones, and their origin keeps its state.
    const StreamState* here = mNodes[node].streams->find(stream);
    const std::size_t port = here ? here->port : 0;
    for (std::size_t c : mNodes[node].consumers) {
        // A sub-stream reaches its port's consumers only. The family's own stream reaches every
        // consumer, also those of other ports, without data (Delivery) and ending there when
        // it closes: so that their units close even when no sub-stream comes on their port, and
        // a checkpoint node below another port replays.
        if (mNodes[c].upstreamPort != port && stream != family) continue;
        // Its members are read from this node's checkpoints when its groups run.
        if (mNodes[c].shards) continue;
        const UnitRole role = mLifecycle.roleOf(c, family);
        if (role == UnitRole::None) {
            // Nodes above a replaying one have nothing to do, but it sits below them.
            if (stream == family && mNodes[c].gather == Gather::PerStream) activateBelow(c, stream);
            continue;
        }
        NodeRuntime& cn = mNodes[c];
        // A replaying node sends the family's streams itself: what is made above never reaches it.
        if (role == UnitRole::Replay && stream != family) continue;
        if (const StreamState* seen = cn.streams->find(stream); seen && seen->isActive) continue;
        StreamState& cs = cn.streams->make(stream);
        cs.isActive = true;
        if (role == UnitRole::Replay) {
            replayFromCheckpoint(cn, stream);
        } else {
            cs.queue = std::make_unique<EdgeBuffer>(cn.spill, cn.metrics->spill,
                                                    &cn.streams->budget(), cn.streams->tag());
        }
        // Ascending without sorting: families are planned in id order, and a stream made later
        // has a larger id than every stream planned before it.
        cn.openStreams.push_back(stream);
        cn.markReady(stream);
        mLifecycle.pairOpened(c, stream);
        if (cn.gather == Gather::PerStream || role == UnitRole::Replay) activateBelow(c, stream);
    }
}

void RerunActivation::formGroups(NodeRuntime& n) {
    // Held while the groups form: retiring the members of a group that is done or replayed
    // closes their pairs before the group's own pair opens, and the run must not end in between,
    // e.g. when a checkpointed gathering node replays below a node whose streams were all done.
    mLifecycle.holdOpen();
    FormedGroups formed = mFormation.form(n, mPlan, mLifecycle.units(), mLifecycle.families());
    for (FormedGroup& group : formed.groups) {
        const std::uint32_t id = mLifecycle.makeStream(n.index, group.info, StreamLifecycle::kOwnFamily);
        const UnitDecision decision = mPlan.decide(n.index, group.key, group.name, &formed.below);
        const UnitRole role = decision.roles.at(n.index);
        StreamState& st = n.streams->at(id);
        st.isSubstreamOrigin = false;
        st.inInfo = std::move(group.info);
        st.inInfo.id = id;
        st.hasInInfo = true;
        st.isUpstreamClosed = true;
        st.members = std::move(group.liveMembers);
        for (std::uint32_t member : st.members) n.streams->at(member).group = id;
        if (role == UnitRole::Run) {
            st.isGroup = true;
            st.isOpened = false;
            st.isStoredGroup = static_cast<bool>(n.shards);
            st.storedMembers = std::move(group.storedMembers);
        } else {
            // Done before (or replayed from its checkpoint): its members are not needed.
            for (std::uint32_t member : st.members) mLifecycle.retireMember(n.index, member);
            st.members.clear();
        }
        if (role == UnitRole::None) n.metrics->addCounter("units_skipped", 1);
        n.openStreams.push_back(id);
        n.markReady(id);
        applyDecision(n.index, id, group.name, decision);
        if (role == UnitRole::Replay) replayFromCheckpoint(n, id);
        mLifecycle.pairOpened(n.index, id);
        if (role == UnitRole::None) mLifecycle.close(n.index, id);
    }
    if (n.shards) mLifecycle.releaseHold();  // the pair held since the run started
    mLifecycle.releaseHold();
}

void RerunActivation::registerShards(std::size_t node, const ShardSegment& segment,
                                     const CheckpointIndex& index, bool wasAwaited) {
    for (std::size_t c : mNodes[node].consumers) {
        NodeRuntime& cn = mNodes[c];
        if (!cn.shards) continue;
        cn.shards->add(segment, index, [](const std::string& member) {
            return member.substr(member.rfind('/') + 1);
        });
        if (wasAwaited && cn.awaitedCheckpoints > 0) --cn.awaitedCheckpoints;
        if (!wasAwaited) cn.metrics->addCounter("shard_indexes_read", 1);
    }
}

} // namespace rf
