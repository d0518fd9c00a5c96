# The composition root: the only code that sees both engine/ and operators/.
add_library(rangeflow_cli OBJECT
    cli.cpp
    ops_command.cpp
    plan_command.cpp
    run_command.cpp
    status_command.cpp
    submit_command.cpp
    slurm_scripts.cpp
    report_command.cpp
    synth_command.cpp
    validate_command.cpp
)
target_compile_features(rangeflow_cli PUBLIC cxx_std_20)
target_compile_definitions(rangeflow_cli PUBLIC RANGEFLOW_VERSION="${PROJECT_VERSION}")
target_link_libraries(rangeflow_cli
    PUBLIC rangeflow::operators rangeflow::engine
    PRIVATE nlohmann_json::nlohmann_json rangeflow_warnings)

add_executable(rangeflow main.cpp)
target_link_libraries(rangeflow PRIVATE rangeflow_cli rangeflow_warnings)
