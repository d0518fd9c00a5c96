#include "operators/voxels/merged_voxel_header.h"

#include "engine/errors.h"

namespace rf {

const VoxelInfo& requireMergedVoxel(const PayloadPtr& header, const std::string& what,
                                    std::string_view op, std::string_view perScanHint) {
    const auto* info = dynamic_cast<const VoxelInfo*>(header.get());
    if (!info)
        throw RuntimeError(what + " carries " +
                           (header ? "a '" + std::string(header->kind()) + "' header"
                                   : std::string("no header")) +
                           ", but " + std::string(op) + " needs merged voxel meshes with a '" +
                           std::string(kVoxelInfoKind) + "' header (the mesh pieces of merge)");
    if (!info->isMerged())
        throw RuntimeError(what + " is the mesh of scan '" + info->scan->name + "' in " +
                           info->voxel.name() + "; " + std::string(op) + " " +
                           std::string(perScanHint));
    return *info;
}

void requireMergedVoxels(const StreamInfo& in, std::string_view op, std::string_view perScanHint) {
    if (in.header || !in.memberHeaders.empty())
        requireMergedVoxel(in.header, "stream '" + in.name + "'", op, perScanHint);
    for (std::size_t m = 0; m < in.memberHeaders.size(); ++m)
        requireMergedVoxel(in.memberHeaders[m],
                           "stream '" + (m < in.memberNames.size() ? in.memberNames[m] : in.name) +
                               "'",
                           op, perScanHint);
}

} // namespace rf
