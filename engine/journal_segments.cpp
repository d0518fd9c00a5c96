/// @file
/// @brief Journal segments: their names, reading them all, the one split per phase.
#include "engine/journal_segments.h"

#include "engine/errors.h"
#include "engine/journal.h"

#include <algorithm>

namespace rf {

std::filesystem::path journalPathOf(const std::filesystem::path& workDir, const RunPart& part) {
    return part.isWhole() ? workDir / "journal" : workDir / "journal.d" / part.label();
}

std::vector<RunPart> journalSegments(const std::filesystem::path& workDir) {
    std::vector<std::string> names;
    std::error_code ec;
    for (std::filesystem::directory_iterator it(workDir / "journal.d", ec), end; !ec && it != end;
         it.increment(ec))
        if (it->is_regular_file(ec)) names.push_back(it->path().filename().string());
    std::sort(names.begin(), names.end());
    std::vector<RunPart> parts;
    for (const std::string& name : names) {
        // A label is a flag with '-' for ':' and "-of-" for '/'.
        std::string flag = name;
        if (const auto of = flag.find("-of-"); of != std::string::npos) {
            flag.replace(of, 4, "/");
            if (const auto dash = flag.find('-'); dash != std::string::npos) flag[dash] = ':';
        }
        try {
            RunPart part = parseRunPart(flag);
            if (part.label() == name) parts.push_back(part);
        } catch (const UsageError&) {
            // Not a segment (an editor's backup, say): not part of the journal.
        }
    }
    return parts;
}

std::vector<std::string> readWholeJournal(const std::filesystem::path& workDir,
                                          const std::filesystem::path& except) {
    std::vector<std::filesystem::path> files{workDir / "journal"};
    for (const RunPart& part : journalSegments(workDir)) files.push_back(journalPathOf(workDir, part));
    std::vector<std::string> records;
    for (const auto& file : files) {
        if (!except.empty() && file == except) continue;
        std::vector<std::string> more = readJournalRecords(file);
        records.insert(records.end(), std::make_move_iterator(more.begin()),
                       std::make_move_iterator(more.end()));
    }
    return records;
}

std::set<int> partCountsOf(const std::vector<RunPart>& segments, PartPhase phase) {
    std::set<int> counts;
    for (const RunPart& s : segments)
        if (s.phase == phase) counts.insert(s.count);
    return counts;
}

void requireSameSplit(const std::filesystem::path& workDir, const RunPart& part) {
    if (part.phase != PartPhase::Inputs && part.phase != PartPhase::Groups) return;
    std::vector<std::string> others;
    int otherCount = 0;
    for (const RunPart& s : journalSegments(workDir))
        if (s.phase == part.phase && s.count != part.count) {
            others.push_back(s.label());
            otherCount = s.count;
        }
    if (others.empty()) return;
    std::string list;
    for (const auto& o : others) list += (list.empty() ? "" : ", ") + o;
    throw RuntimeError("--part " + part.flag() + ": the " + std::string(phaseWord(part.phase)) +
                       " phase of " + workDir.string() + " is already split into " +
                       std::to_string(otherCount) + " parts (" + (workDir / "journal.d").string() +
                       ": " + list + "), and slices of different counts overlap: run it as " +
                       std::string(phaseWord(part.phase)) + ":K/" + std::to_string(otherCount) +
                       ", or delete those segments to split it anew (their units then run again)");
}

} // namespace rf
