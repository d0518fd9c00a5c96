# What reads and writes the engine's files (graphs, settings, journal, checkpoints, spill) without
# the scheduler that runs graphs: the fuzz targets (tests/fuzz) build and link only this.
add_library(rangeflow_engine_files STATIC
    errors.cpp
    params.cpp
    chunk.cpp
    graph.cpp
    graph_yaml.cpp
    registry.cpp
    journal.cpp
    rerun_plan.cpp
    run_part.cpp
    spill.cpp
    stream_checkpoint.cpp
    atomic_file.cpp
    file_identity.cpp
)
target_include_directories(rangeflow_engine_files PUBLIC ${PROJECT_SOURCE_DIR})
target_compile_features(rangeflow_engine_files PUBLIC cxx_std_20)
target_link_libraries(rangeflow_engine_files
    PUBLIC Threads::Threads
    PRIVATE yaml-cpp zstd::libzstd_shared nlohmann_json::nlohmann_json rangeflow_warnings)
if(RANGEFLOW_FUZZ)
    return()
endif()

add_library(rangeflow_engine STATIC
    edge_buffer.cpp
    memory_budget.cpp
    held_bytes.cpp
    metrics.cpp
    scheduler.cpp
    node_runtime.cpp
    dispatch_policy.cpp
    group_formation.cpp
    delivery.cpp
    memory_relief.cpp
    journal_status.cpp
    stream_table.cpp
    checkpoint_shards.cpp
    progress_display.cpp
    checkpoint_replay.cpp
    unit_ledger.cpp
    stream_lifecycle.cpp
    rerun_activation.cpp
    unit_recorder.cpp
    commit_queue.cpp
    job_runner.cpp
    run_services.cpp
    work_lock.cpp
    journal_segments.cpp
    part_readiness.cpp
    node_clock.cpp
    run_timeline.cpp
    run_report_html.cpp
)
add_library(rangeflow::engine ALIAS rangeflow_engine)
target_include_directories(rangeflow_engine PUBLIC ${PROJECT_SOURCE_DIR})
target_compile_features(rangeflow_engine PUBLIC cxx_std_20)
target_link_libraries(rangeflow_engine
    PUBLIC rangeflow_engine_files TBB::tbb Threads::Threads
    PRIVATE yaml-cpp zstd::libzstd_shared nlohmann_json::nlohmann_json rangeflow_warnings)
