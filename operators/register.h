/// @file
/// @brief The `register` sink (seed §3.3): gathers every scan's samples (sample_points) and
/// registers them (registerScans(): the overlap graph, pairwise point-to-plane ICP, the identity
/// scan at the graph's centre, the pose graph), then writes the result as a MeshAlign `.aln`,
/// which `transform aln:` applies, and a JSON report (registration_report.h).
///
/// The .aln gives each scan its motion from its frame as register sees it (that of the scans as
/// read, when only filter and subsample come between) to the identity scan's; its mesh lines are
/// the scan names + ".ply", so transform matches them by stem whatever the scans' file names.
#pragma once

#include "engine/operator.h"
#include "operators/registration/scan_registration.h"

#include <cstdint>
#include <filesystem>
#include <memory>
#include <vector>

namespace rf {

/// Serial, Gather::All: every scan's samples arrive, scan after scan in name order, and wait in
/// a hold buffer (accounted, spillable); close() registers them and writes both files
/// atomically (writeFileAtomically), recorded as the run's outputs, so a rerun whose inputs did
/// not change reads nothing. The pairs of one target run on the run's workers at once
/// (Context::forEachIndex); each is a pure function of its two scans, so the result is the
/// same for any --threads. While close() works it reports the pairs aligned of those planned
/// (Context::reportSteps, "pairs"), for the progress display.
///
/// Dense targets (SampleRole::Target, when sample_points keeps them) wait in a hold buffer of
/// their own and are loaded one at a time, in scan order, for the pairs whose target that scan
/// is: a pair aligns the source scan's samples to the target scan's dense target. For `level`,
/// the loop closures' second pass (close_loops) loads them again: both passes read them in
/// place (HoldBuffer::read), so a spilled target is written to disk once.
///
/// Memory: the held samples; close() reserves closeWorkingBytes(): every scan's samples and
/// occupancy loaded, a k-d tree for each, one moved occupancy and (level) every scan's moved by
/// the solved poses, the largest dense target with its
/// k-d tree, and per worker one pair's ICP temporaries (and, for `level`, its two free-space
/// panoramas).
///
/// Counters: "scans", "pairs" (considered), "pairs_kept", "pairs_not_converged",
/// "pairs_dropped" (outliers of the global solve or, for `level`, without overlap),
/// "pairs_kept_from_poses" (level: kept pairs the loop closures aligned).
class Register final : public Operator {
public:
    /// Bytes per held sample close() may take: the sample loaded (24) and its scan's k-d tree,
    /// which keeps a copy of the samples and an index each (40).
    static constexpr std::size_t kCloseBytesPerSample = 64;
    /// Bytes per sample of the largest scan for one pair's ICP: its correspondences and weights.
    static constexpr std::size_t kIcpBytesPerSample = 64;

    static OperatorSpec spec();
    /// @throw ParamError for an empty `aln`, min_overlap outside [0, 1], an offset, yaw step or
    /// distance that is not positive, distances not coarse to fine.
    explicit Register(const Params& params);

    /// @throw RuntimeError if a member is not a scan's samples stream (no ScanInfo header).
    StreamInfo open(const StreamInfo& in, Context& ctx) override;
    /// Holds the scan's samples.
    void process(const Chunk& in, Emitter& out) override;
    std::size_t workingBytes(const Chunk& in) const override;
    std::size_t closeWorkingBytes() const override;
    /// Registers and writes. When the scans do not join up, writes the report only (with the
    /// pairs tried) and throws. @throw RuntimeError then, as registerScans(), or on an I/O
    /// error.
    void close(Emitter& out) override;

    const ScanRegistrationSettings& settings() const { return mSettings; }

private:
    std::filesystem::path mAln, mReport;
    ScanRegistrationSettings mSettings;
    std::unique_ptr<HoldBuffer> mHeld;
    std::unique_ptr<HoldBuffer> mHeldTargets;
    std::uint64_t mHeldSamples = 0;
    std::uint64_t mMostTargetPoints = 0;
    std::uint64_t mMostSamples = 0;
    std::uint64_t mHeldCells = 0;
    Context* mContext = nullptr;  ///< the node's, for its workers; outlives the operator's run
};

} // namespace rf
