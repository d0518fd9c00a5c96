# rangeflow-accuracy: distances from merged meshes to the synthetic scene (bench/README.md).
add_executable(rangeflow-accuracy mesh_accuracy_main.cpp)
target_link_libraries(rangeflow-accuracy PRIVATE rangeflow_mesh_accuracy rangeflow_warnings)
