# In-source builds would litter the tree with generated files that git then has to ignore.
if(CMAKE_SOURCE_DIR STREQUAL CMAKE_BINARY_DIR)
    message(FATAL_ERROR "In-source builds are not supported: use a preset, e.g. cmake --preset dev")
endif()
