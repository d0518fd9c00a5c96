add_library(rangeflow_warnings INTERFACE)
target_compile_options(rangeflow_warnings INTERFACE
    -Wall -Wextra -Wpedantic -Wshadow -Wconversion -Wnon-virtual-dtor -Woverloaded-virtual
    $<$<BOOL:${RANGEFLOW_WERROR}>:-Werror>)
