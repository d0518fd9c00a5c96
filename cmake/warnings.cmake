add_library(rangeflow_warnings INTERFACE)
target_compile_options(rangeflow_warnings INTERFACE
    -Wall -Wextra -Wpedantic -Wshadow -Wconversion -Wnon-virtual-dtor -Woverloaded-virtual
    # clang's -Wconversion also warns on sign changes, which GCC's (the project's compiler) does
    # not; the fuzz build (clang) keeps GCC's set.
    $<$<CXX_COMPILER_ID:Clang>:-Wno-sign-conversion>
    $<$<BOOL:${RANGEFLOW_WERROR}>:-Werror>)
