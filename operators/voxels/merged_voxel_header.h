/// @file
/// @brief The check every operator after merge makes when a stream opens: its header is a merged
/// voxel's (VoxelInfo of no scan), with one message for every way it is not.
#pragma once

#include "engine/chunk.h"
#include "engine/operator.h"
#include "operators/voxels/voxel_shard.h"

#include <string>
#include <string_view>

namespace rf {

/// The stream's merged voxel header.
/// @param what names the stream in messages, e.g. "stream 'all/voxel_1_0_0'".
/// @param op the operator that takes it.
/// @param perScanHint what `op` takes instead of per-scan meshes, e.g. "takes merge output, one
///        mesh per voxel, not per-scan meshes".
/// @throw RuntimeError if the header is missing, not a VoxelInfo, or one scan's.
const VoxelInfo& requireMergedVoxel(const PayloadPtr& header, const std::string& what,
                                    std::string_view op, std::string_view perScanHint);

/// requireMergedVoxel for a gathered stream (Gather::All): its own header when it has one or has
/// members, and every member's header, each named by its member's name in messages.
/// @throw RuntimeError as requireMergedVoxel.
void requireMergedVoxels(const StreamInfo& in, std::string_view op, std::string_view perScanHint);

} // namespace rf
