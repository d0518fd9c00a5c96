# rangeflow-accuracy: distances from merged meshes to the synthetic scene and the topology of
# their union (bench/README.md).
add_executable(rangeflow-accuracy mesh_accuracy_main.cpp)
target_link_libraries(rangeflow-accuracy PRIVATE rangeflow_mesh_accuracy rangeflow_mesh_topology
    rangeflow_warnings)

# rangeflow-simplify: decimate's per-voxel levels against one simplification of the whole welded
# mesh: `whole` makes the latter, `distance` measures either against the full mesh
# (bench/README.md, bench/decimate-compare.sh).
add_executable(rangeflow-simplify simplify_compare_main.cpp area_samples.cpp
    nearest_triangle_grid.cpp whole_mesh_simplify.cpp)
target_link_libraries(rangeflow-simplify PRIVATE rangeflow_mesh_accuracy rangeflow_mesh_topology
    meshoptimizer::meshoptimizer rangeflow_warnings)

# rangeflow-pfm2ptx: a synthetic PFM scan as Leica PTX, for benchmarking read_ptx (RESULTS.md).
add_executable(rangeflow-pfm2ptx pfm_to_ptx_main.cpp)
target_link_libraries(rangeflow-pfm2ptx PRIVATE rangeflow::operators rangeflow_warnings)
target_include_directories(rangeflow-pfm2ptx PRIVATE ${PROJECT_SOURCE_DIR})

# rangeflow-bin-bench: binTile (bin_to_voxel's kernel) alone against the original kernel:
# points/s of each and a check that their outputs are the same bytes.
add_executable(rangeflow-bin-bench bin_tile_main.cpp bin_tile_reference.cpp)
target_link_libraries(rangeflow-bin-bench PRIVATE rangeflow::operators rangeflow_warnings)
target_include_directories(rangeflow-bin-bench PRIVATE ${PROJECT_SOURCE_DIR})

add_test(NAME bench.accuracy_topology_report
    COMMAND ${CMAKE_COMMAND} -DACCURACY=$<TARGET_FILE:rangeflow-accuracy>
            -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/accuracy_topology_check
            -P ${CMAKE_CURRENT_SOURCE_DIR}/accuracy_topology_check.cmake)

add_test(NAME bench.simplify_whole_and_distance
    COMMAND ${CMAKE_COMMAND} -DSIMPLIFY=$<TARGET_FILE:rangeflow-simplify>
            -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/simplify_compare_check
            -P ${CMAKE_CURRENT_SOURCE_DIR}/simplify_compare_check.cmake)

# rangeflow-registration-bench: seconds per pair of ICP and the level search on rendered scans
# of about 20 k and 50 k samples (bench/RESULTS.md, "Issue 13: registration's core").
add_executable(rangeflow-registration-bench registration_bench_main.cpp
    ${PROJECT_SOURCE_DIR}/tests/registration/rendered_samples.cpp)
target_link_libraries(rangeflow-registration-bench PRIVATE rangeflow::operators rangeflow_warnings)
target_include_directories(rangeflow-registration-bench PRIVATE ${PROJECT_SOURCE_DIR})

# rangeflow-registration-pairs: ICP's accuracy on the pairs of a ring of rendered scans, for
# registration's choices (bench/RESULTS.md, "Issue 13, session 7").
add_executable(rangeflow-registration-pairs registration_pairs_main.cpp
    ${PROJECT_SOURCE_DIR}/tests/registration/rendered_samples.cpp)
target_link_libraries(rangeflow-registration-pairs PRIVATE rangeflow::operators rangeflow_warnings)
target_include_directories(rangeflow-registration-pairs PRIVATE ${PROJECT_SOURCE_DIR})

# rangeflow-parts-index-bench: a voxels part's loading of bin's shard indexes, every entry against
# its own buckets' only (bench/RESULTS.md, "Issue 16: parts").
add_executable(rangeflow-parts-index-bench parts_index_main.cpp)
target_link_libraries(rangeflow-parts-index-bench PRIVATE rangeflow_engine rangeflow_warnings)
