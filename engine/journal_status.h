/// @file
/// @brief What the journal says of every stream the sources discovered (rangeflow status): for
/// each scan, each unit of its region (done, stale and why, pending, not journaled), and one line
/// per gathering node below, whose units are gathered streams known only once they form.
#pragma once

#include "engine/graph.h"
#include "engine/node_runtime.h"
#include "engine/rerun_plan.h"
#include "engine/scheduler.h"

#include <vector>

namespace rf {

/// @param nodes set up, with their sources' streams discovered; @param plan made from the work
/// directory's journal (predictFromJournal is called here). Reads outputs' stamps, writes nothing.
std::vector<StreamStatus> journalStatus(const GraphSpec& graph,
                                        const std::vector<NodeRuntime>& nodes, RerunPlan& plan);

} // namespace rf
