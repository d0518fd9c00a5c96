/// @file
/// @brief The journal of a run split into parts: each part appends to a segment of its own,
/// `journal.d/<label>` in the shared work directory (one writer per file, so parts never take a
/// lock and need no flock across nodes), and every run reads the whole journal: `journal` and
/// every segment. A reader may find a segment's last record torn while its part still runs: like
/// a torn journal tail, that record is not a record (readJournalRecords), and its unit is not
/// done.
#pragma once

#include "engine/run_part.h"

#include <filesystem>
#include <set>
#include <string>
#include <vector>

namespace rf {

/// Where `part` appends its records: `journal` for a whole run, else `journal.d/<label>`.
std::filesystem::path journalPathOf(const std::filesystem::path& workDir, const RunPart& part);

/// The segments in `journal.d`, by file name (sorted), as parts (files named otherwise are left
/// out).
std::vector<RunPart> journalSegments(const std::filesystem::path& workDir);

/// The valid records of `journal` and of every segment, in that order (segments by name),
/// leaving out the file `except` (the caller's own, which it reads as it opens it).
/// @throw RuntimeError naming the file on an I/O error.
std::vector<std::string> readWholeJournal(const std::filesystem::path& workDir,
                                          const std::filesystem::path& except = {});

/// The part counts (N) that segments of `phase` were written with.
std::set<int> partCountsOf(const std::vector<RunPart>& segments, PartPhase phase);

/// @throw RuntimeError naming the segments when a segment of `part`'s phase was written by
/// parts of another N: slices of different N overlap, so the phase would be neither complete
/// nor done once.
void requireSameSplit(const std::filesystem::path& workDir, const RunPart& part);

} // namespace rf
