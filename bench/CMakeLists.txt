# rangeflow-accuracy: distances from merged meshes to the synthetic scene (bench/README.md).
add_executable(rangeflow-accuracy mesh_accuracy_main.cpp)
target_link_libraries(rangeflow-accuracy PRIVATE rangeflow_mesh_accuracy rangeflow_warnings)

# rangeflow-pfm2ptx: a synthetic PFM scan as Leica PTX, for benchmarking read_ptx (RESULTS.md).
add_executable(rangeflow-pfm2ptx pfm_to_ptx_main.cpp)
target_link_libraries(rangeflow-pfm2ptx PRIVATE rangeflow::operators rangeflow_warnings)
target_include_directories(rangeflow-pfm2ptx PRIVATE ${PROJECT_SOURCE_DIR})
