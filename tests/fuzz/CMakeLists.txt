# libFuzzer targets, one per input kind (README.md here). Built only with RANGEFLOW_FUZZ (the
# `fuzz` preset), by clang: of the engine only its file readers (rangeflow_engine_files, without
# the scheduler) are compiled instrumented, and of the operators only the readers the targets
# call.
if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "RANGEFLOW_FUZZ needs clang (libFuzzer): use the fuzz preset, or "
                        "-DCMAKE_CXX_COMPILER=clang++-14")
endif()

add_library(rangeflow_fuzz_readers STATIC
    ${PROJECT_SOURCE_DIR}/operators/formats/aln_format.cpp
    ${PROJECT_SOURCE_DIR}/operators/formats/pfm_format.cpp
    ${PROJECT_SOURCE_DIR}/operators/formats/ply_format.cpp
    ${PROJECT_SOURCE_DIR}/operators/formats/ptx_format.cpp
    ${PROJECT_SOURCE_DIR}/operators/formats/scan_sidecar.cpp
    ${PROJECT_SOURCE_DIR}/operators/range_image/range_image.cpp
    ${PROJECT_SOURCE_DIR}/operators/support/quoted_text.cpp
    ${PROJECT_SOURCE_DIR}/operators/voxels/grid_file.cpp
    ${PROJECT_SOURCE_DIR}/operators/voxels/voxel_grid.cpp
    ${PROJECT_SOURCE_DIR}/operators/voxels/voxel_shard.cpp
    fuzz_registry.cpp
)
target_link_libraries(rangeflow_fuzz_readers PUBLIC rangeflow_engine_files Eigen3::Eigen
    nlohmann_json::nlohmann_json PRIVATE rangeflow_warnings)
target_include_directories(rangeflow_fuzz_readers PUBLIC ${PROJECT_SOURCE_DIR})

set(rangeflow_fuzz_targets
    pfm ptx sidecar graph_yaml aln translations grid_file ply journal checkpoint spill_block)
# Seconds each target runs as a ctest test (the CI's short run); bench/fuzz.sh runs longer.
set(RANGEFLOW_FUZZ_TEST_SECONDS 5 CACHE STRING "seconds per fuzz target in ctest")
foreach(name IN LISTS rangeflow_fuzz_targets)
    add_executable(fuzz_${name} fuzz_${name}.cpp)
    target_link_libraries(fuzz_${name} PRIVATE rangeflow_fuzz_readers zstd::libzstd_shared
        rangeflow_warnings)
    target_link_options(fuzz_${name} PRIVATE -fsanitize=fuzzer)
    add_test(NAME fuzz.${name}
        COMMAND bash ${PROJECT_SOURCE_DIR}/bench/fuzz.sh ${RANGEFLOW_FUZZ_TEST_SECONDS} ${name})
    set_tests_properties(fuzz.${name} PROPERTIES
        ENVIRONMENT "RANGEFLOW_FUZZ_BUILD=${CMAKE_BINARY_DIR}" RUN_SERIAL TRUE
        TIMEOUT 300)
endforeach()
# The campaign script (bench/fuzz-campaign.sh) on one target, as a user runs it.
add_test(NAME fuzz.campaign COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/campaign_test.sh)
set_tests_properties(fuzz.campaign PROPERTIES
    ENVIRONMENT "RANGEFLOW_FUZZ_BUILD=${CMAKE_BINARY_DIR}" RUN_SERIAL TRUE TIMEOUT 120)
