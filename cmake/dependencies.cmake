# Every dependency comes from Debian 12's archive (see README). TBB first, in CONFIG mode, so that
# OpenVDB's bundled FindTBB.cmake cannot shadow TBB's own config.
find_package(Threads REQUIRED)
find_package(TBB CONFIG REQUIRED)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(zstd CONFIG REQUIRED)
find_package(yaml-cpp CONFIG REQUIRED)
find_package(nlohmann_json 3 CONFIG REQUIRED)
list(APPEND CMAKE_MODULE_PATH /usr/lib/x86_64-linux-gnu/cmake/OpenVDB)
find_package(OpenVDB REQUIRED)
if(RANGEFLOW_BUILD_TESTS)
    find_package(Catch2 2 REQUIRED)
    include(Catch)
endif()
