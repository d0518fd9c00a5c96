/// @file
/// @brief What each phase of a split run has done, from the whole journal: the units a later
/// phase reads (every input stream at the per-input phase's cut nodes, every group at the
/// per-group phase's), which part holds each, and whether it is done. A part refuses to start
/// while a phase before its own is incomplete, naming what is missing and which part makes it;
/// `rangeflow status` shows the same per part.
#pragma once

#include "engine/rerun_plan.h"
#include "engine/run_part.h"

#include <filesystem>
#include <string>
#include <vector>

namespace rf {

/// One unit a later phase reads.
struct PhaseUnit {
    std::size_t node = 0;  ///< the cut node that leaves it
    std::string name;      ///< the input stream's or the group's name
    int slice = 0;         ///< the part (K) of `count` that holds it; 0 when count is 0
    bool isDone = false;
};

struct PhaseProgress {
    PartPhase phase = PartPhase::Inputs;
    int count = 0;  ///< N the slices are computed for (0: none)
    /// False when the units cannot be listed yet (the groups are known only once every input
    /// stream's cut-node unit is journaled).
    bool isKnown = true;
    std::vector<PhaseUnit> units;
};

/// `rangeflow status` of a split run: every phase's units, by the N its segments show.
struct SplitStatus {
    std::vector<RunPart> segments;     ///< journal.d, by name
    std::vector<PhaseProgress> phases;  ///< Inputs, then Groups if the graph has it
    bool hasFinal = false;              ///< the graph has a final phase
    bool isFinalDone = false;           ///< nothing below the inputs' gathering nodes is left
};

/// The units of `phase` (Inputs or Groups) with their parts among `count`. `scans`: every
/// discovered source stream with its key.
PhaseProgress phaseProgress(PartPhase phase, int count, const PartPhases& phases,
                            const RerunPlan& plan, const std::vector<RerunPlan::SourceUnit>& scans);

/// @throw RuntimeError when a phase before `part`'s is incomplete in `workDir`: which node has
/// not finished which units (the first few named), which parts make them (from the N found in
/// the journal's segments), and what to do.
void requirePartReady(const RunPart& part, const PartPhases& phases, const RerunPlan& plan,
                      const std::vector<RerunPlan::SourceUnit>& scans,
                      const std::filesystem::path& workDir);

} // namespace rf
