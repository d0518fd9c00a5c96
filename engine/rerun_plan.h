/// @file
/// @brief What a rerun must do: the journal key of every unit of work, and for each unit whether
/// its node runs it, replays it from a checkpoint, or has nothing to do.
///
/// A unit is one node's work for one family of streams: a scan (the source stream and every
/// sub-stream made from it) at the nodes between its source and the first gathering node, or one
/// gathered stream (and what is made from it) at a gathering node and below it.
///
/// Keys (Bazel-style action keys): a source's unit hashes the rangeflow version, the node (id, op,
/// parameters) and the scan's name and input identity (path, size, mtime); every node below
/// hashes its upstream unit's key with its own id, op and parameters; a gathered stream hashes the
/// gathering node with every member's name and upstream key, in name order. Parameters that name
/// an input file (ParamSpec::unit "input file") add that file's identity. So a changed parameter
/// changes the keys of its node and of everything below, a touched scan those of its units and of
/// the gathered streams it feeds, and nothing else.
///
/// Roles, decided bottom-up when a family's streams appear (at discovery for scans, when a
/// gathering node forms its streams for those): a sink runs a unit unless the journal holds its
/// key with every output unchanged (the same stat stamp, or else the same size and CRC-32C on a
/// full read: file_identity.h); any other node runs it only if a node
/// below needs it, and replays it instead when it is a checkpoint node whose checkpoint for that
/// key is intact. A gathering node at the bottom of a scan's region takes every scan (its streams
/// are not known before they are formed); below a gathering node, one that gathers again predicts
/// its streams from the groups formed above it and takes nothing when those are done.
#pragma once

#include "engine/graph.h"
#include "engine/registry.h"
#include "engine/run_part.h"

#include <nlohmann/json.hpp>

#include <cstdint>
#include <filesystem>
#include <map>
#include <memory>
#include <optional>
#include <set>
#include <string>
#include <utility>
#include <vector>

namespace rf {

enum class UnitRole : std::uint8_t {
    None,    ///< nothing to do: the node does not see the family
    Run,     ///< the node processes the family (a gathering node at a region's bottom: takes it)
    Replay,  ///< the node sends its checkpointed output instead of processing
};

/// A journal record (JSON) of a finished unit:
///   {"node": id, "unit": name, "key": K, "outputs": [{"path","size","crc32c","stamp"}...],
///    "checkpoint": {"path", "size", "max_chunk_bytes"}}   (checkpoint only at checkpoint nodes)
using UnitRecord = nlohmann::json;

/// The roles and keys of one family's units in one region.
struct UnitDecision {
    std::map<std::size_t, UnitRole> roles;   ///< by node index; nodes of the region only
    std::map<std::size_t, std::string> keys; ///< by node index; "" = not journaled
};

class RerunPlan {
public:
    /// @param records the journal's valid records, in order (later ones win for a key).
    RerunPlan(const GraphSpec& graph, const Registry& registry, std::string version,
              const std::vector<std::string>& records);

    /// Key of a source's unit; "" when the source gives no input identity.
    std::string sourceKey(std::size_t node, const std::string& streamName,
                          const std::string& sourceIdentity) const;
    /// Key of a gathered stream at `node`: members as (stream name, upstream unit key), in the
    /// order the node sees them; "" if any member key is "".
    std::string groupKey(std::size_t node, const std::string& groupName,
                         const std::vector<std::pair<std::string, std::string>>& members) const;

    using Siblings = std::vector<std::pair<std::string, std::string>>;  ///< (name, key)
    struct Prediction;
    /// Gathering node below a top → what it will form.
    using Predicted = std::map<std::size_t, Prediction>;
    struct Prediction {
        std::map<std::string, std::string> keys;  ///< the key of every stream it forms, by name
        /// What the gathering nodes below it will form from those (never null).
        std::shared_ptr<const Predicted> below;
    };

    /// The streams that the gathering nodes below `top` will form from `siblings`, every
    /// (name, key) of the streams `top` formed together (empty for sources), and recursively
    /// below those. Sub-streams made between are named by their maker's journal record, under
    /// the unit key the maker has for that sibling; a gathering node whose members cannot be
    /// known so (no record, or sub-streams of a node that also sends its input) is left out.
    /// Computed once per set of siblings, so deciding each sibling costs O(1) groups, not O(n).
    Predicted predictBelow(std::size_t top, const Siblings& siblings) const;

    /// Decides the region that starts at node `top` for a family named `topName` whose unit key
    /// there is `topKey`. `below`: predictBelow() of the streams `top` formed with this one
    /// (gathering tops); null for sources, whose gathering nodes take every scan unless
    /// predictFromJournal() found all their streams done.
    UnitDecision decide(std::size_t top, const std::string& topKey, const std::string& topName = "",
                        const Predicted* below = nullptr) const;

    /// A scan's source unit, for predictFromJournal.
    struct SourceUnit {
        std::size_t node;
        std::string name, key;
    };
    /// Predicts, before any scan is read, the streams every gathering node at the bottom of the
    /// scans' regions will form: from the scans' keys, and for sub-streams from the journal
    /// record of the node that made them (it lists their names by port). A gathering node all of
    /// whose streams, and everything below them, are done then takes no scan, so an unchanged
    /// rerun reads no scan and replays no checkpoint. Call once, with every scan, before decide().
    void predictFromJournal(const std::vector<SourceUnit>& scans);
    /// The streams (name, key) every gathering node at the bottom of the scans' regions will
    /// form, from the scans' keys and the journal; a node whose members cannot be known so is
    /// left out.
    std::map<std::size_t, Siblings> predictGathers(const std::vector<SourceUnit>& scans) const;
    /// After predictFromJournal: whether gathering node `node` takes no scan, every stream it
    /// forms and everything below them being done.
    bool isGatherDone(std::size_t node) const { return mDoneGathers.count(node) > 0; }

    /// Decide for one part of a split run only (run_part.h): units of a later phase, or of this
    /// phase and not held, do nothing; a cut node of this phase runs its held units unless they
    /// are done, though no node below takes them here. Null (the default): the whole run.
    void setPart(const PartScope* part) { mPart = part; }
    const PartScope* part() const { return mPart; }

    /// Whether `node`'s unit `key` is journaled with its outputs (and checkpoint) intact.
    bool isUnitDone(std::size_t node, const std::string& key) const { return isDone(node, key); }

    /// The intact record for `key` (every output and the checkpoint unchanged), or null with
    /// `why` set when there is none.
    const UnitRecord* intactRecord(const std::string& key, std::string* why = nullptr) const;
    /// The journal's record for `key`, intact or not, or null.
    const UnitRecord* recordOf(const std::string& key) const;
    /// A record for the same node and unit name under another key (for "stale"), or null.
    const UnitRecord* earlierRecord(std::size_t node, const std::string& unitName,
                                    const std::string& key) const;

    /// Checkpoint files named by journal records of `node`'s unit `unitName` under keys other
    /// than `key`: they can never be replayed again once `key` is done. Thread-safe.
    std::vector<std::filesystem::path> checkpointsUnderOtherKeys(std::size_t node,
                                                                 const std::string& unitName,
                                                                 const std::string& key) const;
    /// Journal records of `node`, under any key.
    std::size_t recordCount(std::size_t node) const;
    /// Nodes in the region below `top` (PerStream consumers, recursively, and the gathering
    /// nodes that end it), in topological order, `top` first.
    std::vector<std::size_t> region(std::size_t top) const;
    bool isGathering(std::size_t node) const;
    bool isSink(std::size_t node) const;
    const std::vector<std::size_t>& consumers(std::size_t node) const { return mConsumers[node]; }

private:
    std::string nodeText(std::size_t node) const;
    std::string chainKey(const std::string& upstreamKey, std::size_t node) const;
    bool isDone(std::size_t node, const std::string& key) const;
    /// The stream a gathering node in `mode` puts a member stream named `memberName` in.
    static std::string groupOf(Gather mode, const std::string& memberName);
    using Members = std::vector<std::pair<std::string, std::string>>;  ///< (name, upstream key)
    /// The streams of the family whose stream at `top` is `name` under `topKey` that reach the
    /// gathering node `gather` of top's region, or nullopt when they cannot be known before
    /// they are made (see predictBelow).
    std::optional<Members> membersAt(std::size_t top, std::size_t gather, const std::string& name,
                                     const std::string& topKey) const;

    const GraphSpec& mGraph;
    const Registry& mRegistry;
    std::string mVersion;
    std::vector<std::vector<std::size_t>> mConsumers;  ///< by node, in file order
    std::vector<int> mUpstream;                        ///< by node; -1 for sources
    std::vector<std::string> mNodeText;                ///< by node
    std::map<std::string, UnitRecord> mByKey;
    std::map<std::pair<std::string, std::string>, std::vector<std::string>> mKeysByUnit;
    /// By key: "" = intact, else why not. A cache: checking reads every output.
    mutable std::map<std::string, std::string> mIntact;
    std::set<std::size_t> mDoneGathers;  ///< predictFromJournal: gathering nodes with nothing to do
    const PartScope* mPart = nullptr;
};

/// 96 bits of two independent hashes, hex: a journal key (not adversarial, only unique).
std::string unitKeyOf(const std::string& text);

} // namespace rf
