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
option(RANGEFLOW_FUZZ "Build only the libFuzzer targets of tests/fuzz (clang, ASan + UBSan) and \
the libraries they need" OFF)

include(cmake/dependencies.cmake)
include(cmake/warnings.cmake)

if(RANGEFLOW_FUZZ)
    # Every object the targets link is instrumented; the targets add libFuzzer's main.
    add_compile_options(-fsanitize=address,undefined -fno-sanitize-recover=undefined
        -fsanitize=fuzzer-no-link -fno-omit-frame-pointer)
    add_link_options(-fsanitize=address,undefined)
    add_subdirectory(engine)
    enable_testing()
    add_subdirectory(tests/fuzz)
    return()
endif()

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
