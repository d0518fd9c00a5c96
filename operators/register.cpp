/// @file
/// @brief register: hold every scan's samples, register them at close(), write .aln and report.
#include "operators/register.h"

#include "engine/atomic_file.h"
#include "engine/errors.h"
#include "operators/formats/aln_format.h"
#include "operators/range_image/range_image.h"
#include "operators/registration/point_samples_payload.h"
#include "operators/registration/registration_report.h"

#include <algorithm>
#include <stdexcept>
#include <string>

namespace rf {

namespace {

std::vector<AlignmentEntry> alnEntries(const ScanRegistration& registration) {
    std::vector<AlignmentEntry> entries;
    for (std::size_t k = 0; k < registration.scans.size(); ++k) {
        AlignmentEntry entry;
        entry.written = registration.scans[k] + ".ply";
        for (int r = 0; r < 4; ++r)
            for (int c = 0; c < 4; ++c)
                entry.matrix[static_cast<std::size_t>(4 * r + c)] = registration.poses[k](r, c);
        // The solver's last row is 0 0 0 1 up to rounding; transform wants it exact.
        entry.matrix[12] = entry.matrix[13] = entry.matrix[14] = 0;
        entry.matrix[15] = 1;
        entries.push_back(std::move(entry));
    }
    return entries;
}

} // namespace

OperatorSpec Register::spec() {
    const IcpSettings icp;
    const LevelAlignmentSettings level;
    ParamSpec aln = paramSpec("aln", ParamType::String, std::nullopt, "output file",
                              "the MeshAlign .aln to write: per scan (mesh line <scan>.ply) its "
                              "motion into the identity scan's frame, for transform's aln");
    ParamSpec report = paramSpec("report", ParamType::String, std::string(), "output file",
                                 "the JSON report to write (pairs, overlaps, RMS before and "
                                 "after, iterations, residuals, the identity scan); \"\" = none");
    ParamSpec initial = paramSpec(
        "initial", ParamType::String, std::string("given"), "",
        "given: the scans' current frames are roughly aligned (ICP starts there); level: the "
        "scans are not pre-aligned but level, so each pair starts from a yaw and offset search",
        std::nullopt, std::nullopt, {"given", "level"});
    return OperatorSpec{
        .op = "register",
        .summary = "register all scans from their samples (overlap graph, point-to-plane ICP, "
                   "pose graph) and write a MeshAlign .aln and a JSON report, atomically",
        .inputs = {{"samples", kPointSamplesKind}},
        .outputs = {},
        .params =
            {
                aln,
                report,
                initial,
                paramSpec("min_overlap", ParamType::Double, 0.3, "fraction",
                          "pairs sharing at least this fraction of the smaller scan's coarse "
                          "cells are aligned (given: under the current frames; level: once "
                          "aligned)",
                          0.0, 1.0),
                paramSpec("icp_distances", ParamType::DoubleList, icp.maxDistances, "m",
                          "ICP's correspondence distances, coarse to fine"),
                paramSpec("max_offset", ParamType::Double, 15.0, "m",
                          "level: the largest horizontal offset between two scans' frames the "
                          "search covers"),
                paramSpec("yaw_step", ParamType::Double, level.yawStepDeg, "degrees",
                          "level: the yaw search's step"),
                paramSpec("level_partners", ParamType::Int,
                          std::int64_t{ScanRegistrationSettings{}.levelPartners}, "scans",
                          "level: each scan is searched against the scans this many places "
                          "before and after it in name order (numbers by value; around: the "
                          "last and the first are neighbours), so name them in the order they "
                          "were taken; 0 = every pair, n(n-1)/2 searches",
                          0.0, 10000.0),
                paramSpec("max_partners", ParamType::Int,
                          std::int64_t{ScanRegistrationSettings{}.maxPartners}, "pairs",
                          "given, and level's loop closures: of the overlapping pairs, align "
                          "only each scan's this many largest overlaps (and a tree of the "
                          "largest that joins every scan), so scans that all overlap cost "
                          "O(n) ICPs, not O(n^2); 0 = every overlapping pair",
                          0.0, 10000.0),
                paramSpec("close_loops", ParamType::Bool, ScanRegistrationSettings{}.closeLoops,
                          "", "level: once the searched pairs join every scan, align again by "
                          "ICP, from the solved poses, the pairs that overlap under them but "
                          "were not kept or not tried (loops the search missed), and solve "
                          "again with them"),
            },
        // Serial: the samples are held in order and the registration runs once, at close().
        .concurrency = Concurrency::Serial,
        .gather = Gather::All,
    };
}

Register::Register(const Params& params)
    : mAln(params.getString("aln")), mReport(params.getString("report")) {
    if (mAln.empty())
        throw ParamError("aln", "must name the .aln file to write, e.g. \"out/scans.aln\"");
    mSettings.initial =
        params.getString("initial") == "level" ? InitialPoses::Level : InitialPoses::Given;
    mSettings.minOverlap = params.getDouble("min_overlap");
    if (!(mSettings.minOverlap >= 0 && mSettings.minOverlap <= 1))
        throw ParamError("min_overlap", "must be in [0, 1], got " +
                                            std::to_string(mSettings.minOverlap));
    const auto positive = [&params](const char* name) {
        const double v = params.getDouble(name);
        if (!(v > 0)) throw ParamError(name, "must be more than 0, got " + std::to_string(v));
        return v;
    };
    mSettings.level.maxOffset = positive("max_offset");
    mSettings.level.yawStepDeg = positive("yaw_step");
    mSettings.levelPartners = static_cast<int>(params.getInt("level_partners"));
    mSettings.closeLoops = params.getBool("close_loops");
    mSettings.maxPartners = static_cast<int>(params.getInt("max_partners"));
    const std::vector<double>& distances = params.getDoubleList("icp_distances");
    if (distances.empty())
        throw ParamError("icp_distances", "must list at least one distance (m)");
    for (std::size_t k = 0; k < distances.size(); ++k) {
        if (!(distances[k] > 0))
            throw ParamError("icp_distances", "distance " + std::to_string(k + 1) +
                                                  " must be more than 0 m");
        if (k > 0 && !(distances[k] < distances[k - 1]))
            throw ParamError("icp_distances",
                             "must go from coarse to fine (each less than the one before)");
    }
    mSettings.icp.maxDistances = distances;
    if (!mReport.empty() && std::filesystem::absolute(mReport).lexically_normal() ==
                                std::filesystem::absolute(mAln).lexically_normal())
        throw ParamError("report", "is the same file as aln; give each its own path");
}

StreamInfo Register::open(const StreamInfo& in, Context& ctx) {
    if (mHeld) throw std::logic_error("register: open() called twice on one instance");
    for (std::size_t m = 0; m < in.memberHeaders.size(); ++m) {
        const auto* scan = dynamic_cast<const ScanInfo*>(in.memberHeaders[m].get());
        if (!scan)
            throw RuntimeError("register: stream '" +
                               (m < in.memberNames.size() ? in.memberNames[m] : in.name) +
                               "' is not a scan's samples; register takes sample_points' output");
    }
    mHeld = ctx.makeHoldBuffer();
    mHeldTargets = ctx.makeHoldBuffer();
    mContext = &ctx;
    return in;
}

void Register::process(const Chunk& in, Emitter& out) {
    (void)out;
    if (!mHeld) throw std::logic_error("register: process() before open()");
    const auto& payload = in.as<PointSamplesPayload>();
    if (payload.role() == SampleRole::Target) {
        mMostTargetPoints = std::max<std::uint64_t>(mMostTargetPoints, payload.samples().size());
        mHeldTargets->push(in.payload);
        return;
    }
    mHeldSamples += payload.samples().size();
    mHeldCells += payload.cells().size();
    mMostSamples = std::max<std::uint64_t>(mMostSamples, payload.samples().size());
    mHeld->push(in.payload);
}

std::size_t Register::workingBytes(const Chunk& in) const {
    (void)in;
    return 0;
}

std::size_t Register::closeWorkingBytes() const {
    // The samples come out of the hold buffer into plain memory, a tree for each, per worker
    // one pair's ICP (and free space), and the cells with one moved copy, and (level, the loop
    // closures) all of them moved by the solved poses.
    const auto workers = static_cast<std::uint64_t>(mContext ? std::max(mContext->workers(), 1) : 1);
    const std::uint64_t freeSpace = mSettings.initial == InitialPoses::Level
                                        ? 2 * FreeSpacePanorama::bytes(mSettings.freeSpace)
                                        : 0;
    return static_cast<std::size_t>(mHeldSamples * kCloseBytesPerSample +
                                    mMostTargetPoints * kCloseBytesPerSample +
                                    workers * (mMostSamples * kIcpBytesPerSample + freeSpace) +
                                    3 * mHeldCells * sizeof(std::uint64_t));
}

void Register::close(Emitter& out) {
    if (!mHeld) throw std::logic_error("register: close() before open()");
    std::vector<PointSamples> scans;
    std::vector<CellSet> occupancy;
    std::vector<std::size_t> sampleCounts;
    ScanRegistrationSettings settings = mSettings;
    while (PayloadPtr held = mHeld->pop()) {
        const auto* payload = dynamic_cast<const PointSamplesPayload*>(held.get());
        if (!payload) throw std::logic_error("register: held a payload that is not samples");
        if (!scans.empty() && payload->cellSize() != settings.overlapCell)
            throw RuntimeError("register: scan '" + payload->samples().scan +
                               "' has occupancy cells of " + std::to_string(payload->cellSize()) +
                               " m but scan '" + scans.front().scan + "' of " +
                               std::to_string(settings.overlapCell) +
                               " m; give every sample_points node the same occupancy_cell");
        settings.overlapCell = payload->cellSize();
        scans.push_back(payload->samples());
        occupancy.push_back(payload->cells());
        sampleCounts.push_back(scans.back().size());
    }
    // Targets come in the samples' order (each scan's two payloads arrive together), and
    // registerScans asks for them in increasing scan index. One pass pops them, so each one's
    // memory goes once it is used; the loop closures' pass (level) asks again from a lower
    // index, so then they are read in place, and a spilled one is read from disk again
    // instead of being written there a second time.
    const bool isReadTwice = settings.initial == InitialPoses::Level && settings.closeLoops;
    std::size_t nextTarget = 0;
    const TargetLoader loadTarget = [&](std::size_t scan) {
        PayloadPtr held;
        if (isReadTwice)
            held = mHeldTargets->read(scan);
        else
            for (; nextTarget <= scan; ++nextTarget) held = mHeldTargets->pop();
        if (!held)
            throw RuntimeError("register: scan '" + scans[scan].scan +
                               "' has no dense target, though other scans do; give every "
                               "sample_points node the same max_target_points");
        const auto* payload = dynamic_cast<const PointSamplesPayload*>(held.get());
        if (!payload || payload->samples().scan != scans[scan].scan)
            throw std::logic_error("register: dense targets out of step with the samples");
        // Empty: the scan's samples are dense enough to be its target (sample_points.h).
        return payload->samples().size() == 0 ? scans[scan] : payload->samples();
    };
    if (mHeldTargets->size() != 0 && mHeldTargets->size() != scans.size())
        throw RuntimeError("register: " + std::to_string(mHeldTargets->size()) + " of " +
                           std::to_string(scans.size()) +
                           " scans have a dense target; give every sample_points node the same "
                           "max_target_points");
    const ForEachIndex forEach = [this](std::size_t count,
                                        const std::function<void(std::size_t)>& body) {
        mContext->forEachIndex(count, body);
    };
    const PairProgress progress = [this](std::size_t aligned, std::size_t planned) {
        mContext->reportSteps(aligned, planned, "pairs");
    };
    const ScanRegistration registration =
        registerScans(scans, occupancy, settings,
                      mHeldTargets->size() != 0 ? loadTarget : TargetLoader{}, forEach, progress);
    scans.clear();
    occupancy.clear();

    std::uint64_t kept = 0, unconverged = 0, dropped = 0, fromPoses = 0;
    for (const PairRegistration& p : registration.pairs) {
        kept += p.status == PairStatus::Kept;
        fromPoses += p.status == PairStatus::Kept && p.fromPoses;
        unconverged += p.status == PairStatus::NotConverged;
        dropped += p.status == PairStatus::DroppedOutlier || p.status == PairStatus::NoOverlap;
    }
    out.count("scans", registration.scans.size());
    out.count("pairs", registration.pairs.size());
    out.count("pairs_kept", kept);
    out.count("pairs_not_converged", unconverged);
    out.count("pairs_dropped", dropped);
    out.count("pairs_kept_from_poses", fromPoses);

    // The report also when the scans do not join up: which pairs overlapped, which converged,
    // is what the user needs to decide what to change. There is no .aln to write then.
    if (!mReport.empty())
        writeFileAtomically(mReport,
                            registrationReportJson(registration, settings, sampleCounts));
    if (!registration.failure.empty())
        throw RuntimeError(registration.failure +
                           (mReport.empty() ? "" : "; every pair is in " + mReport.string()));
    writeFileAtomically(mAln, formatAln(alnEntries(registration)));
    out.recordOutput(mAln);
    if (!mReport.empty()) out.recordOutput(mReport);
}

} // namespace rf
