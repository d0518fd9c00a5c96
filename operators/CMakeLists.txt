add_library(rangeflow_operators STATIC
    adjust_frame.cpp
    all_operators.cpp
    barrier.cpp
    bin_to_voxel.cpp
    filter.cpp
    measure_extent.cpp
    merge.cpp
    read_pfm.cpp
    read_ptx.cpp
    stitch.cpp
    subsample.cpp
    transform.cpp
    triangulate.cpp
    write_grid.cpp
    write_pfm.cpp
    write_ply.cpp
    common/aln_format.cpp
    common/grid_normals.cpp
    common/iso_surface.cpp
    common/mesh_piece.cpp
    common/output_claims.cpp
    common/pfm_format.cpp
    common/ply_format.cpp
    common/ptx_format.cpp
    common/quoted_text.cpp
    common/range_image.cpp
    common/scan_sidecar.cpp
    common/tsdf_volume.cpp
    common/voxel_grid.cpp
    common/voxel_shard.cpp
    synth/scanner.cpp
    synth/scene.cpp
)
add_library(rangeflow::operators ALIAS rangeflow_operators)
target_compile_features(rangeflow_operators PUBLIC cxx_std_20)
target_link_libraries(rangeflow_operators
    PUBLIC rangeflow::engine Eigen3::Eigen
    PRIVATE OpenVDB::openvdb nlohmann_json::nlohmann_json rangeflow_warnings)
