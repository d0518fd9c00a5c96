add_library(rangeflow_test_support STATIC
    support/collect_sink.cpp
    support/fake_source.cpp
    support/forged_checkpoint.cpp
    support/operator_kit.cpp
    support/temp_dir.cpp
    support/tmpfs_mount.cpp
)
target_link_libraries(rangeflow_test_support PUBLIC rangeflow::engine Catch2::Catch2
    PRIVATE rangeflow_warnings)
target_include_directories(rangeflow_test_support PUBLIC ${PROJECT_SOURCE_DIR})

# Distances from meshes to the synthetic scene's true surface: for tests and bench/.
add_library(rangeflow_mesh_accuracy STATIC support/mesh_accuracy.cpp)
target_link_libraries(rangeflow_mesh_accuracy PUBLIC rangeflow::operators PRIVATE rangeflow_warnings)
target_include_directories(rangeflow_mesh_accuracy PUBLIC ${PROJECT_SOURCE_DIR})

# Welding, edges, components and boundary loops of a union of meshes: for tests and bench/.
add_library(rangeflow_mesh_topology STATIC support/mesh_topology.cpp)
target_link_libraries(rangeflow_mesh_topology PUBLIC rangeflow::operators PRIVATE rangeflow_warnings)
target_include_directories(rangeflow_mesh_topology PUBLIC ${PROJECT_SOURCE_DIR})

# A test that cannot run here (no tmpfs, ...) says WARN("not run: <why>") and returns: ctest then
# reports it as skipped, not passed.
set(rangeflow_not_run "not run: ")

add_executable(rangeflow_engine_tests
    engine/atomic_file_test.cpp
    engine/commit_queue_test.cpp
    engine/held_bytes_test.cpp
    engine/checkpoint_replay_test.cpp
    engine/chunk_test.cpp
    engine/edge_buffer_test.cpp
    engine/gather_test.cpp
    engine/graph_yaml_test.cpp
    engine/journal_test.cpp
    engine/memory_budget_test.cpp
    engine/ordered_test.cpp
    engine/progress_display_test.cpp
    engine/rerun_activation_test.cpp
    engine/run_end_test.cpp
    engine/run_failure_test.cpp
    engine/run_part_test.cpp
    engine/run_services_test.cpp
    engine/params_test.cpp
    engine/ports_test.cpp
    engine/node_clock_test.cpp
    engine/run_timeline_test.cpp
    engine/scheduler_test.cpp
    engine/spill_test.cpp
    engine/spill_fuzz_test.cpp
    engine/stream_checkpoint_test.cpp
    engine/stream_lifecycle_test.cpp
    engine/unit_ledger_test.cpp
    engine/work_lock_test.cpp
)
target_link_libraries(rangeflow_engine_tests PRIVATE rangeflow::engine rangeflow_test_support
    Catch2::Catch2WithMain zstd::libzstd_shared rangeflow_warnings)
target_compile_definitions(rangeflow_engine_tests PRIVATE
    RANGEFLOW_TEST_DATA="${CMAKE_CURRENT_SOURCE_DIR}")
catch_discover_tests(rangeflow_engine_tests TEST_PREFIX "engine."
    PROPERTIES SKIP_REGULAR_EXPRESSION "${rangeflow_not_run}")

add_executable(rangeflow_operators_tests
    operators/adjust_frame_test.cpp
    operators/all_operators_test.cpp
    operators/aln_format_test.cpp
    operators/barrier_test.cpp
    operators/bin_to_voxel_test.cpp
    operators/clean_test.cpp
    operators/crop_box_test.cpp
    operators/decimate_test.cpp
    operators/fill_holes_test.cpp
    operators/filter_test.cpp
    operators/smooth_row_test.cpp
    operators/grid_file_test.cpp
    operators/grid_normals_test.cpp
    operators/hole_filling_test.cpp
    operators/iso_surface_test.cpp
    operators/measure_extent_test.cpp
    operators/mesh_components_test.cpp
    operators/merge_test.cpp
    operators/mesh_accuracy_test.cpp
    operators/mesh_piece_test.cpp
    operators/mesh_topology_test.cpp
    operators/pfm_format_test.cpp
    operators/range_image_test.cpp
    operators/read_pfm_test.cpp
    operators/read_ptx_test.cpp
    operators/scene_test.cpp
    operators/sites_test.cpp
    operators/simplify_voxel_mesh_test.cpp
    operators/stitch_test.cpp
    operators/subsample_test.cpp
    operators/transform_test.cpp
    operators/tsdf_volume_test.cpp
    operators/triangulate_test.cpp
    operators/write_grid_test.cpp
    operators/write_pfm_test.cpp
    operators/write_ply_test.cpp
    operators/ply_format_test.cpp
    operators/seam_holes_test.cpp
    registration/icp_test.cpp
    registration/icp_settling_test.cpp
    registration/free_space_test.cpp
    registration/level_pair_test.cpp
    registration/level_alignment_test.cpp
    registration/pose_graph_test.cpp
    registration/rendered_samples.cpp
    support/image_kit.cpp
    support/split_surface.cpp
)
target_compile_definitions(rangeflow_operators_tests PRIVATE
    RANGEFLOW_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
target_link_libraries(rangeflow_operators_tests PRIVATE rangeflow::operators
    rangeflow_mesh_accuracy rangeflow_mesh_topology rangeflow_test_support Catch2::Catch2WithMain
    rangeflow_warnings meshoptimizer::meshoptimizer)
catch_discover_tests(rangeflow_operators_tests TEST_PREFIX "operators."
    PROPERTIES SKIP_REGULAR_EXPRESSION "${rangeflow_not_run}")

add_executable(rangeflow_cli_tests
    cli/clean_graph_test.cpp
    cli/cli_test.cpp
    cli/decimate_graph_test.cpp
    cli/fault_test.cpp
    cli/graphs_test.cpp
    cli/merge_graph_test.cpp
    cli/parts_test.cpp
    cli/report_browser_test.cpp
    cli/report_command_test.cpp
    cli/resume_test.cpp
    cli/scale_test.cpp
    cli/submit_test.cpp
    cli/site_graph_test.cpp
    cli/wrap_graph_test.cpp
)
target_link_libraries(rangeflow_cli_tests PRIVATE rangeflow_cli rangeflow_test_support
    rangeflow_mesh_accuracy
    Catch2::Catch2WithMain rangeflow_warnings)
target_compile_definitions(rangeflow_cli_tests PRIVATE
    RANGEFLOW_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    RANGEFLOW_TEST_OUTPUT_DIR="${CMAKE_CURRENT_BINARY_DIR}")
target_compile_definitions(rangeflow_cli_tests PRIVATE RANGEFLOW_BINARY="$<TARGET_FILE:rangeflow>")
add_dependencies(rangeflow_cli_tests rangeflow)
catch_discover_tests(rangeflow_cli_tests TEST_PREFIX "cli."
    PROPERTIES SKIP_REGULAR_EXPRESSION "${rangeflow_not_run}")

# Registration (issue 13): samples, overlap graph, the .aln writer, and register.yaml end to end
# on synthetic scans moved by known motions.
add_executable(rangeflow_registration_tests
    registration/aln_writer_test.cpp
    registration/normal_space_sampling_test.cpp
    registration/overlap_graph_test.cpp
    registration/pair_selection_test.cpp
    registration/point_samples_payload_test.cpp
    registration/register_graph_test.cpp
    registration/registration_operators_test.cpp
    registration/scan_registration_test.cpp
    registration/survey_order_test.cpp
    registration/synth_motion_test.cpp
    registration/uniform_surface_sampling_test.cpp
    support/image_kit.cpp
)
target_link_libraries(rangeflow_registration_tests PRIVATE rangeflow_cli rangeflow::operators
    rangeflow_test_support rangeflow_mesh_accuracy Catch2::Catch2WithMain rangeflow_warnings)
target_compile_definitions(rangeflow_registration_tests PRIVATE
    RANGEFLOW_SOURCE_DIR="${PROJECT_SOURCE_DIR}" RANGEFLOW_BINARY="$<TARGET_FILE:rangeflow>")
add_dependencies(rangeflow_registration_tests rangeflow)
catch_discover_tests(rangeflow_registration_tests TEST_PREFIX "registration."
    PROPERTIES SKIP_REGULAR_EXPRESSION "${rangeflow_not_run}")

add_test(NAME cli.has_help COMMAND rangeflow --help)
set_tests_properties(cli.has_help PROPERTIES PASS_REGULAR_EXPRESSION "Usage: rangeflow")
add_test(NAME cli.version_matches COMMAND rangeflow --version)
set_tests_properties(cli.version_matches PROPERTIES
    PASS_REGULAR_EXPRESSION "rangeflow ${PROJECT_VERSION}")
# Issue 16: `rangeflow submit --slurm` on a single-node Slurm cluster it starts and tears down;
# SKIPPED (exit 77, reason printed) where Slurm cannot run (not root, not installed).
add_test(NAME cli.slurm_parts
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/slurm_parts_test.sh $<TARGET_FILE:rangeflow>
            ${PROJECT_SOURCE_DIR})
set_tests_properties(cli.slurm_parts PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 300)
add_test(NAME architecture.layering
    COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${PROJECT_SOURCE_DIR}
            -P ${CMAKE_CURRENT_SOURCE_DIR}/architecture_check.cmake)

add_test(NAME tests.names_have_no_semicolons
         COMMAND ${CMAKE_COMMAND}
                 "-DBINARIES=$<TARGET_FILE:rangeflow_engine_tests>|$<TARGET_FILE:rangeflow_operators_tests>|$<TARGET_FILE:rangeflow_cli_tests>|$<TARGET_FILE:rangeflow_registration_tests>"
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/test_names_check.cmake)
