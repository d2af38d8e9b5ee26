# The orchestrator library (study definitions, scheduling, store, fitting, cluster) and the
# `triax` command line.
add_library(orchestrator
  cli/arguments.cpp
  cli/bench_command.cpp
  cli/build_info.cpp
  cli/calibrate_command.cpp
  cli/cluster_command.cpp
  cli/commands.cpp
  cli/contact_curve_command.cpp
  cli/cpu_guard.cpp
  cli/export_command.cpp
  cli/fit_command.cpp
  cli/inspect_command.cpp
  cli/instruction_sets_compiled.cpp
  cli/plot_command.cpp
  cli/plotting_scripts.cpp
  cli/run_command.cpp
  cli/stability_command.cpp
  cli/study_command.cpp
  cli/table.cpp
  cluster/shard_merge.cpp
  cluster/slurm.cpp
  cluster/submission.cpp
  format/duration_text.cpp
  format/json_writer.cpp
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
set_source_files_properties(cli/instruction_sets_compiled.cpp PROPERTIES
  COMPILE_DEFINITIONS "TRIAX_COMPILED_TARGET=\"${TRIAX_COMPILED_TARGET}\"")
# The start-up check of the CPU runs before any code compiled for AVX2/AVX-512: baseline x86-64
# for its own file (the last -march given wins).
if(CMAKE_SYSTEM_PROCESSOR MATCHES "x86_64|AMD64")
  set_source_files_properties(cli/cpu_guard.cpp PROPERTIES COMPILE_OPTIONS "-march=x86-64;-mtune=generic")
endif()
# The git commit of the sources, rewritten at every build when it changed (`triax --version`).
add_custom_target(triax_git_commit
  COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${PROJECT_SOURCE_DIR}
          -DOUTPUT=${CMAKE_CURRENT_BINARY_DIR}/generated/triax_git_commit.h
          -P ${PROJECT_SOURCE_DIR}/cmake/write_git_commit.cmake
  BYPRODUCTS ${CMAKE_CURRENT_BINARY_DIR}/generated/triax_git_commit.h
  COMMENT "git commit for triax --version" VERBATIM)
add_dependencies(orchestrator triax_git_commit)
target_include_directories(orchestrator PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/generated)

add_executable(triax cli/main.cpp)
target_link_libraries(triax PRIVATE orchestrator)
