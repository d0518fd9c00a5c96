cmake_minimum_required(VERSION 3.25)

include(cmake/prelude.cmake)

project(rangeflow
    VERSION 0.1.0
    DESCRIPTION "Out-of-core streaming dataflow engine: range scans to merged meshes on small machines"
    LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(RANGEFLOW_BUILD_TESTS "Build the Catch2 test suites" ON)
option(RANGEFLOW_BUILD_BENCH "Build the benchmark helpers" ON)
option(RANGEFLOW_WERROR "Treat compiler warnings as errors" OFF)

include(cmake/dependencies.cmake)
include(cmake/warnings.cmake)

add_subdirectory(engine)
add_subdirectory(operators)
add_subdirectory(engine/cli)

if(RANGEFLOW_BUILD_TESTS)
    enable_testing()
    add_subdirectory(tests)
    if(RANGEFLOW_BUILD_BENCH)
        add_subdirectory(bench)
    endif()
endif()
