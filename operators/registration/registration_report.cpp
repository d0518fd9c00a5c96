/// @file
/// @brief The registration report as ordered JSON text.
#include "operators/registration/registration_report.h"

#include <nlohmann/json.hpp>

#include <cmath>
#include <string>

namespace rf {

std::string registrationReportJson(const ScanRegistration& registration,
                                   const ScanRegistrationSettings& settings,
                                   const std::vector<std::size_t>& samples) {
    // ordered_json keeps the keys in the order written, so the text does not depend on a hash.
    nlohmann::ordered_json report;
    report["format"] = "rangeflow-registration";
    report["version"] = 1;
    report["initial"] = settings.initial == InitialPoses::Given ? "given" : "level";
    report["min_overlap"] = settings.minOverlap;
    report["max_partners"] = settings.maxPartners;
    if (settings.initial == InitialPoses::Level) {
        report["level_partners"] = settings.levelPartners;
        report["close_loops"] = settings.closeLoops;
    }
    if (!registration.failure.empty()) report["error"] = registration.failure;
    report["identity_scan"] = registration.failure.empty()
                                  ? nlohmann::ordered_json(registration.scans[registration.identityScan])
                                  : nlohmann::ordered_json(nullptr);
    report["pose_graph_iterations"] = registration.poseGraphIterations;
    nlohmann::ordered_json scans = nlohmann::ordered_json::array();
    for (std::size_t k = 0; k < registration.scans.size(); ++k) {
        nlohmann::ordered_json scan;
        scan["name"] = registration.scans[k];
        scan["samples"] = k < samples.size() ? samples[k] : 0;
        nlohmann::ordered_json matrix = nlohmann::ordered_json::array();
        for (int r = 0; r < 4; ++r)
            for (int c = 0; c < 4; ++c) matrix.push_back(registration.poses[k](r, c));
        scan["matrix"] = std::move(matrix);
        scans.push_back(std::move(scan));
    }
    report["scans"] = std::move(scans);
    nlohmann::ordered_json pairs = nlohmann::ordered_json::array();
    for (const PairRegistration& p : registration.pairs) {
        nlohmann::ordered_json pair;
        pair["target"] = registration.scans[p.target];
        pair["source"] = registration.scans[p.source];
        pair["overlap"] = p.overlap;
        pair["rms_before"] = p.icp.rmsBefore;
        pair["rms_after"] = p.icp.rmsAfter;
        pair["inlier_fraction"] = p.icp.inlierFraction;
        pair["iterations"] = p.icp.iterations;
        pair["converged"] = p.icp.converged;
        pair["conditioning"] = p.icp.conditioning;
        // null when a direction is free (infinite): JSON has no infinity.
        pair["motion_sigma"] = std::isfinite(p.icp.motionSigma)
                                   ? nlohmann::ordered_json(p.icp.motionSigma)
                                   : nlohmann::ordered_json(nullptr);
        pair["correspondences"] = p.icp.correspondences;
        // Which of ICP's gates a pair failed, so a user can tell too little shared surface from
        // a direction the shared surfaces leave free.
        nlohmann::ordered_json why = nlohmann::ordered_json::array();
        if (!p.icp.converged) {
            if (p.icp.inlierFraction < settings.icp.minInlierFraction)
                why.push_back("inlier fraction below " + std::to_string(settings.icp.minInlierFraction) +
                              ": too few samples found a partner on the other scan's surfaces");
            if (p.icp.conditioning < settings.icp.minConditioning)
                why.push_back("conditioning below " + std::to_string(settings.icp.minConditioning) +
                              ": the shared surfaces leave a direction of motion almost free");
            if (!(p.icp.motionSigma <= settings.icp.maxMotionSigma))
                why.push_back("motion sigma above " + std::to_string(settings.icp.maxMotionSigma) +
                              " m: the inliers' residuals leave the motion too loosely determined");
            if (why.empty())
                why.push_back("the finest scale did not settle within " +
                              std::to_string(settings.icp.maxIterationsPerScale) + " iterations");
        }
        pair["not_converged_because"] = std::move(why);
        pair["status"] = pairStatusName(p.status);
        const bool isInGraph = p.status == PairStatus::Kept ||
                               p.status == PairStatus::DroppedOutlier;
        pair["residual"] = isInGraph ? nlohmann::ordered_json(p.residual) : nullptr;
        // Where ICP started: the given poses, the level search, or the poses the searched
        // pairs gave (a loop closure).
        pair["start"] = settings.initial == InitialPoses::Given ? "given"
                        : p.fromPoses                         ? "poses"
                                                              : "search";
        pair["candidates"] = p.candidates;
        pair["free_space_violation"] = p.freeSpaceViolation;
        nlohmann::ordered_json motion = nlohmann::ordered_json::array();
        for (int r = 0; r < 4; ++r)
            for (int c = 0; c < 4; ++c) motion.push_back(p.icp.motion(r, c));
        pair["motion"] = std::move(motion);
        // The pair's weight in the global solve, row-major over (rx, ry, rz, tx, ty, tz) of a
        // left-multiplied increment of the target frame (1/rad², 1/m²), so a user can solve the
        // graph again or see what each pair claims.
        if (p.icp.converged) {
            const Eigen::Matrix<double, 6, 6> weight = graphInformation(p.icp, settings);
            nlohmann::ordered_json information = nlohmann::ordered_json::array();
            for (int r = 0; r < 6; ++r)
                for (int c = 0; c < 6; ++c) information.push_back(weight(r, c));
            pair["graph_information"] = std::move(information);
        } else {
            pair["graph_information"] = nullptr;
        }
        pairs.push_back(std::move(pair));
    }
    report["pairs"] = std::move(pairs);
    return report.dump(2) + "\n";
}

} // namespace rf
