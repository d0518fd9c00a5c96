/// @file
/// @brief What the engine keeps per unit of work (a node's work for one family of streams: a
/// scan, or a gathered stream) and what it leaves when the unit finishes: the checkpoint of what
/// a checkpoint node sent, committed, and the unit's journal record (rerun_plan.h reads both).
/// The scheduler decides when; this file knows the file names and the record's fields.
#pragma once

#include "engine/checkpoint_shards.h"
#include "engine/file_identity.h"
#include "engine/held_bytes.h"
#include "engine/memory_budget.h"
#include "engine/operator.h"
#include "engine/rerun_plan.h"
#include "engine/stream_checkpoint.h"

#include <cstdint>
#include <filesystem>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace rf {

/// A final output a unit wrote, with its size and CRC-32C if the writer summed them as it wrote
/// (AtomicFile::content()); without them the record is made by reading the file back.
struct UnitOutput {
    std::filesystem::path path;
    std::optional<FileContent> content;
};

/// One node's work for one family of streams (rerun_plan.h).
struct Unit {
    std::string name;  ///< the family's name: its scan, or its gathered stream
    std::string key;   ///< "" = never journaled
    UnitRole role = UnitRole::None;
    bool isGatherInput = false;  ///< a gathering node taking a scan: its units are its groups
    std::uint64_t openPairs = 0;
    std::vector<UnitOutput> outputs;
    std::unique_ptr<CheckpointWriter> checkpoint;       ///< checkpoint nodes that run it
    std::shared_ptr<HeldBytes> checkpointHeld;  ///< what its writer's buffers hold, accounted
    std::map<std::pair<std::size_t, std::string>, std::uint32_t> checkpointStreams;  ///< by port, name
    std::uint64_t maxChunkBytes = 0;
    StreamInfo own;  ///< the family's stream as this node sends it, kept when the unit finishes
    /// Journaled units: the names of the sub-streams made, by output port, so that a rerun can
    /// predict what a gathering node below will form (RerunPlan::predictFromJournal).
    std::vector<std::vector<std::string>> substreams;
    bool areSubstreamsNamed = true;  ///< false: one did not start with the family's name
};

/// A run's units by (node, family): the family is its source stream's or gathered stream's id.
using UnitMap = std::map<std::pair<std::size_t, std::uint32_t>, Unit>;

/// A journal record whose outputs' fields are filled in only when text() is called: their stat
/// stamps must be taken once the files are under their final names (a rename changes a file's
/// ctime), which may be after the unit finished (CommitQueue).
class PendingRecord {
public:
    /// The record's JSON text: {node, unit, key, outputs [{path, size, crc32c, stamp}],
    /// substreams?, checkpoint?}. An output's size and CRC come from its UnitOutput::content,
    /// else from reading it back (fileContent); its stamp from fileStamp. Thread-safe (it only
    /// reads its own fields and the files).
    std::string text() const;
    /// Heap bytes it holds while it waits (about the paths' lengths), for the memory budget.
    std::uint64_t bytes() const;

private:
    friend class UnitLedger;
    std::string mNode, mUnit, mKey;
    std::vector<UnitOutput> mOutputs;
    std::vector<std::vector<std::string>> mSubstreams;
    bool mHasCheckpoint = false;
    std::string mCheckpointPath;
    std::uint64_t mCheckpointSize = 0, mMaxChunkBytes = 0;
};

/// What finishing a unit left.
struct FinishedUnit {
    std::optional<PendingRecord> record;  ///< its journal record; none = not journaled (no key)
    std::optional<ShardSegment> shards;  ///< its checkpoint, when gathering nodes read shards
    CheckpointIndex index;              ///< that checkpoint's index
};

/// Checkpoint files and journal records of one run's units.
class UnitLedger {
public:
    /// Journaled units' checkpoints go to `<workDir>/checkpoints/<node>/`; those of units that
    /// are never journaled (they only hold shards for this run) go to `<spillDir>/shards/<node>/`
    /// and are removed with the spill. What a checkpoint writer's buffers hold is accounted in
    /// `budget` (as an overdraft under the node's tag).
    UnitLedger(std::filesystem::path workDir, std::filesystem::path spillDir, MemoryBudget& budget)
        : mWorkDir(std::move(workDir)), mSpillDir(std::move(spillDir)), mBudget(&budget) {}

    /// Appends one payload the unit sent on (port, relative) to its checkpoint, which is made on
    /// the first, declaring the family's own stream `own` first. Not thread-safe per unit (a
    /// unit's emissions come one at a time). The writer's scratch is covered by `room` first
    /// (CheckpointWriter::appendScratchBytes(), reserved before the job ran), which is lent to
    /// it and given back. @throw RuntimeError on an I/O error.
    void append(std::size_t node, const std::string& nodeId, Unit& unit, const StreamInfo& own,
                std::size_t port, const std::string& relative, const PayloadPtr& header,
                const Payload& payload, Reservation& room) const;

    /// Finishes a unit whose streams have all closed: commits its checkpoint at checkpoint
    /// nodes (made empty if it sent nothing), removes `olderCheckpoints` (the same unit's under
    /// other keys: never replayed again), and drafts its record, listing its outputs (size,
    /// CRC-32C and stamp once PendingRecord::text() is asked). Takes the unit's outputs,
    /// sub-stream names and own stream, which the caller moved out under its lock.
    /// @throw RuntimeError on an I/O error.
    FinishedUnit finish(std::size_t node, const std::string& nodeId, Unit& unit,
                        std::vector<UnitOutput> outputs,
                        std::vector<std::vector<std::string>> substreams, const StreamInfo& own,
                        bool isCheckpointNode, bool keepsShards,
                        const std::vector<std::filesystem::path>& olderCheckpoints) const;

    /// A journaled maker's unit made the sub-stream `fullName` ("<family>/<name>") on `port`:
    /// its record lists it, named from the family's stream, so that a maker below another maker
    /// lists full names. One not named from the family's stream leaves the record without names.
    static void noteSubstream(Unit& unit, std::size_t port, const std::string& fullName);

    /// Whether the journal's record `known` for a unit already says what `fresh` (the record
    /// finish() built for the same key) would: the same node and sub-streams. A maker that is
    /// neither sink nor checkpoint runs again whenever a node below needs its output; its record
    /// is then not appended again, so each key is journaled once and resumed runs do not grow
    /// the journal.
    static bool isSameMakerRecord(const UnitRecord& known, const std::string& fresh);

private:
    void start(std::size_t node, const std::string& nodeId, Unit& unit,
               const StreamInfo& own) const;

    std::filesystem::path mWorkDir, mSpillDir;
    MemoryBudget* mBudget;
};

} // namespace rf
