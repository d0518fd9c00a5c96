# nanoflann: the k-d tree of registration's ICP (header-only).
find_package(nanoflann REQUIRED)

add_library(rangeflow_operators STATIC
    adjust_frame.cpp
    all_operators.cpp
    barrier.cpp
    bin_to_voxel.cpp
    clean.cpp
    crop_box.cpp
    decimate.cpp
    fill_holes.cpp
    filter.cpp
    measure_extent.cpp
    merge.cpp
    read_pfm.cpp
    read_ptx.cpp
    register.cpp
    sample_points.cpp
    stitch.cpp
    subsample.cpp
    transform.cpp
    triangulate.cpp
    write_grid.cpp
    write_pfm.cpp
    write_ply.cpp
    formats/aln_format.cpp
    formats/pfm_format.cpp
    formats/ply_format.cpp
    formats/ptx_format.cpp
    formats/scan_sidecar.cpp
    mesh/hole_filling.cpp
    mesh/seam_holes.cpp
    mesh/seam_runs_payload.cpp
    mesh/iso_surface.cpp
    mesh/mesh_components.cpp
    mesh/mesh_piece.cpp
    mesh/simplify_voxel_mesh.cpp
    mesh/tsdf_volume.cpp
    range_image/grid_normals.cpp
    range_image/smooth_row.cpp
    range_image/range_image.cpp
    registration/icp.cpp
    registration/free_space.cpp
    registration/icp_settling.cpp
    registration/level_alignment.cpp
    registration/normal_space_sampling.cpp
    registration/overlap_graph.cpp
    registration/pair_selection.cpp
    registration/point_samples.cpp
    registration/point_samples_payload.cpp
    registration/pose_graph.cpp
    registration/registration_report.cpp
    registration/scan_registration.cpp
    registration/survey_order.cpp
    registration/uniform_surface_sampling.cpp
    support/output_claims.cpp
    support/quoted_text.cpp
    synth/scanner.cpp
    synth/scene.cpp
    synth/sites.cpp
    voxels/grid_file.cpp
    voxels/voxel_grid.cpp
    voxels/voxel_shard.cpp
    voxels/merged_voxel_header.cpp
)
add_library(rangeflow::operators ALIAS rangeflow_operators)
target_compile_features(rangeflow_operators PUBLIC cxx_std_20)
target_link_libraries(rangeflow_operators
    PUBLIC rangeflow::engine Eigen3::Eigen
    PRIVATE OpenVDB::openvdb nlohmann_json::nlohmann_json meshoptimizer::meshoptimizer
        nanoflann::nanoflann rangeflow_warnings)
