/// @file
/// @brief THE registration list. Adding an operator = one file pair + one line here.
#include "operators/all_operators.h"

#include "operators/adjust_frame.h"
#include "operators/barrier.h"
#include "operators/bin_to_voxel.h"
#include "operators/clean.h"
#include "operators/crop_box.h"
#include "operators/decimate.h"
#include "operators/fill_holes.h"
#include "operators/filter.h"
#include "operators/formats/ply_format.h"
#include "operators/measure_extent.h"
#include "operators/merge.h"
#include "operators/read_pfm.h"
#include "operators/read_ptx.h"
#include "operators/register.h"
#include "operators/sample_points.h"
#include "operators/stitch.h"
#include "operators/subsample.h"
#include "operators/transform.h"
#include "operators/triangulate.h"
#include "operators/write_grid.h"
#include "operators/write_pfm.h"
#include "operators/write_ply.h"
#include "operators/mesh/mesh_piece.h"
#include "operators/mesh/seam_runs_payload.h"
#include "operators/range_image/range_image.h"
#include "operators/registration/point_samples_payload.h"
#include "operators/voxels/voxel_shard.h"

namespace rf {

void registerAllOperators(Registry& registry) {
    using Bytes = std::span<const std::byte>;
    registry.codecs().add(kScanInfoKind, [](Bytes bytes) { return ScanInfo::decode(bytes); });
    registry.codecs().add(kImageTileKind, [](Bytes bytes) { return ImageTile::decode(bytes); });
    registry.codecs().add(kVoxelInfoKind, [](Bytes bytes) { return VoxelInfo::decode(bytes); });
    registry.codecs().add(kVoxelShardKind, [](Bytes bytes) { return VoxelShard::decode(bytes); });
    registry.codecs().add(kMeshPieceKind, [](Bytes bytes) { return MeshPiece::decode(bytes); });
    registry.codecs().add(kExtentKind, [](Bytes bytes) { return ScanExtent::decode(bytes); });
    registry.codecs().add(kSeamRunsKind, [](Bytes bytes) { return SeamRunsPayload::decode(bytes); });
    registry.codecs().add(kPlyFaceRecordsKind,
                          [](Bytes bytes) { return PlyFaceRecords::decode(bytes); });
    registry.codecs().add(kPointSamplesKind,
                          [](Bytes bytes) { return PointSamplesPayload::decode(bytes); });

    registry.add<ReadPfm>();
    registry.add<ReadPtx>();
    registry.add<WritePfm>();
    registry.add<Subsample>();
    registry.add<Transform>();
    registry.add<Barrier>();
    registry.add<AdjustFrame>();
    registry.add<Filter>();
    registry.add<BinToVoxel>();
    registry.add<Triangulate>();
    registry.add<WritePly>();
    registry.add<Merge>();
    registry.add<MeasureExtent>();
    registry.add<WriteGrid>();
    registry.add<Stitch>();
    registry.add<FillHoles>();
    registry.add<Clean>();
    registry.add<Decimate>();
    registry.add<CropBox>();
    registry.add<SamplePoints>();
    registry.add<Register>();
}

} // namespace rf
