# The orchestrator library (study definitions, scheduling, store, fitting, cluster) and the
# `triax` command line.
add_library(orchestrator
  cli/arguments.cpp
  cli/bench_command.cpp
  cli/calibrate_command.cpp
  cli/cluster_command.cpp
  cli/commands.cpp
  cli/contact_curve_command.cpp
  cli/export_command.cpp
  cli/fit_command.cpp
  cli/inspect_command.cpp
  cli/plot_command.cpp
  cli/plotting_scripts.cpp
  cli/run_command.cpp
  cli/stability_command.cpp
  cli/study_command.cpp
  cli/table.cpp
  cluster/shard_merge.cpp
  cluster/slurm.cpp
  cluster/submission.cpp
  fitting/case_validity.cpp
  fitting/fidelity_trade.cpp
  fitting/fits.cpp
  fitting/study_analysis.cpp
  scheduling/case_recording.cpp
  scheduling/cost_estimate.cpp
  scheduling/study_runner.cpp
  scheduling/task_progress.cpp
  store/case_records.cpp
  store/results_store.cpp
  store/schema.cpp
  store/sqlite_connection.cpp
  study/case_file.cpp
  study/stage_graph.cpp
  study/study_file.cpp
  study/toml_text.cpp
)
target_link_libraries(orchestrator PUBLIC engine SQLite::SQLite3 tomlplusplus::tomlplusplus)
target_compile_definitions(orchestrator PRIVATE
  TRIAX_VERSION="${PROJECT_VERSION}" TRIAX_BUILD_TYPE="${CMAKE_BUILD_TYPE}"
  TRIAX_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

add_executable(triax cli/main.cpp)
target_link_libraries(triax PRIVATE orchestrator)
