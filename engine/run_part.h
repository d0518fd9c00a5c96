/// @file
/// @brief A run split into parts: the three phases of a graph, found from its structure, and
/// which units of its phase one part holds.
///
/// Phases, from the graph alone (no operator is named):
/// - per-input (`scans`): the sources and every per-stream node below them, down to the first
///   gathering nodes: each unit is one input stream.
/// - per-group (`voxels`): a gathering node that groups by sub-stream name right below the
///   per-input phase, and the per-stream nodes below it: each unit is one group.
/// - final: everything else (gathering nodes that take every stream, and what is below them).
/// A part runs the units of its phase that it holds. What a later phase reads from an earlier
/// one crosses at a *cut node* (the last node of a phase with a consumer in a later one), which
/// must be a checkpoint node: its journaled checkpoint is what the later phase reads.
///
/// Slices (K of N): input streams by sorted-name ranges per source (every part discovers the
/// same inputs, so they agree, and each gets N-th of them, which is what `--scans-per-task`
/// sizes); groups by their name's hash bucket mod N (groups are known only once the inputs are
/// done, and each part decides from a name alone, with no list to agree on; and it reads only
/// its buckets' entries of the checkpoints' shard indexes).
#pragma once

#include "engine/graph.h"
#include "engine/registry.h"

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <map>
#include <set>
#include <string>
#include <string_view>
#include <vector>

namespace rf {

enum class PartPhase : std::uint8_t { Whole, Inputs, Groups, Final };

/// The command line's word for a phase: "scans", "voxels", "final" ("" for Whole). Per-input
/// units are scans and per-group units voxels in every graph we ship; the phases themselves
/// come from the graph's structure.
std::string_view phaseWord(PartPhase phase);

/// Which part of a run this process is: a phase, and K of N for the first two.
struct RunPart {
    PartPhase phase = PartPhase::Whole;
    int index = 0;  ///< K, 1..count
    int count = 0;  ///< N

    bool isWhole() const { return phase == PartPhase::Whole; }
    /// "scans-2-of-3", "voxels-1-of-4", "final": names its journal segment and its folder.
    std::string label() const;
    /// "scans:2/3", "final": as `--part` takes it.
    std::string flag() const;
};

/// "scans:K/N", "voxels:K/N" or "final". @throw UsageError saying what is accepted.
RunPart parseRunPart(std::string_view text);

/// A part's own folder in the work directory (spill, lock, metrics, report): `parts/<label>`;
/// the work directory itself for a whole run.
std::filesystem::path partRunDir(const std::filesystem::path& workDir, const RunPart& part);

/// Whether the input ranked `rank` (0-based, in name order) of `total` is in slice `index` of
/// `count` (1-based): slice k holds ranks [(k-1)·total/count, k·total/count).
bool rangeSliceHolds(std::size_t rank, std::size_t total, int index, int count);
/// The slice (1-based) of `count` that holds the group named `name`: that of its hash bucket
/// (shard_bucket.h), so that a part finds its groups' shards in its buckets.
int hashSliceOf(const std::string& name, int count);
/// The slice (1-based) of `count` that holds the groups of hash bucket `bucket`: bucket mod count.
int bucketSliceOf(std::uint32_t bucket, int count);

class PartPhases {
public:
    /// @param graph validated.
    PartPhases(const GraphSpec& graph, const Registry& registry);
    const GraphSpec& graph() const { return mGraph; }
    PartPhase phaseOf(std::size_t node) const { return mPhase[node]; }
    /// Some node is in this phase.
    bool has(PartPhase phase) const;
    /// Nodes of `phase` with a consumer in a later phase, in graph order.
    std::vector<std::size_t> cutNodes(PartPhase phase) const;
    /// Whether `node` is a cut node of its phase.
    bool isCut(std::size_t node) const { return mIsCut[node]; }
    /// @throw GraphError at the node when a cut node is not `checkpoint: true` (a later part
    /// could not read what it sent), or when the part's phase has no node.
    void requireSplittable(const RunPart& part) const;

private:
    const GraphSpec& mGraph;
    std::vector<PartPhase> mPhase;
    std::vector<bool> mIsCut;
};

/// One part's view of the run: which of its phase's units it holds. Thread-safe once assigned.
class PartScope {
public:
    PartScope(RunPart part, PartPhases phases) : mPart(part), mPhases(std::move(phases)) {}
    const RunPart& part() const { return mPart; }
    const PartPhases& phases() const { return mPhases; }
    /// The input streams of source `node`, so that ranges can be cut. Call before holds().
    void assignInputs(std::size_t node, std::vector<std::string> names);
    /// Whether this part runs the unit named `name` whose region starts at `top` (a node of this
    /// part's phase: a source, or a gathering node).
    bool holds(std::size_t top, const std::string& name) const;
    /// Whether gathering node `gather` may take groups of hash bucket `bucket` (shard_bucket.h)
    /// in this part: its shards' index entries need reading. False only in a per-group part,
    /// for another part's buckets.
    bool holdsBucket(std::size_t gather, std::uint32_t bucket) const;

private:
    RunPart mPart;
    PartPhases mPhases;
    std::map<std::size_t, std::set<std::string>> mHeldInputs;  ///< by source
};

} // namespace rf
