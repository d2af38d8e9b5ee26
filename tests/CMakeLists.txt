# GoogleTest suite mirroring the source tree: tests/engine/..., tests/orchestrator/...
find_package(GTest REQUIRED)
include(GoogleTest)
add_executable(triax_tests
  engine/cell/periodic_cell_test.cpp
  engine/cell/periodic_images_test.cpp
  engine/contact/hertz_mindlin_test.cpp
  engine/contact/jkr_bond_test.cpp
  engine/contact/lane_kernel_test.cpp
  engine/contact/tangential_force_test.cpp
  engine/dynamics/affine_field_test.cpp
  engine/dynamics/bond_breakage_test.cpp
  engine/dynamics/bonded_pairs_test.cpp
  engine/dynamics/conservation_test.cpp
  engine/dynamics/determinism_test.cpp
  engine/dynamics/pair_collision_test.cpp
  engine/dynamics/rotation_test.cpp
  engine/dynamics/thread_team_test.cpp
  engine/dynamics/work_chunks_test.cpp
  engine/io/case_output_test.cpp
  engine/io/checkpoint_file_test.cpp
  engine/io/packing_io_test.cpp
  engine/neighbour/verlet_list_test.cpp
  engine/observables/contact_count_test.cpp
  engine/observables/lattice_stress_test.cpp
  engine/protocol/peak_confirmation_test.cpp
  engine/protocol/preparation_rotation_test.cpp
  engine/protocol/preparation_target_test.cpp
  engine/protocol/servo_test.cpp
  engine/protocol/triaxial_run_test.cpp
  engine/stability/blow_up_detection_test.cpp
  engine/stability/extremes_test.cpp
  engine/stability/particle_count_test.cpp
  engine/stability/time_step_factor_test.cpp
  orchestrator/cli/command_line_test.cpp
  orchestrator/cli/contact_curve_test.cpp
  orchestrator/cli/cpu_guard_test.cpp
  orchestrator/cli/export_test.cpp
  orchestrator/cli/plot_report_test.cpp
  orchestrator/cluster/shard_merge_test.cpp
  orchestrator/cluster/submission_test.cpp
  orchestrator/fitting/analysis_queries_test.cpp
  orchestrator/format/json_writer_test.cpp
  orchestrator/fitting/case_validity_test.cpp
  orchestrator/fitting/fidelity_trade_test.cpp
  orchestrator/fitting/fits_test.cpp
  orchestrator/fitting/study_groups_test.cpp
  orchestrator/scheduling/case_file_contents_test.cpp
  orchestrator/scheduling/cost_estimate_test.cpp
  orchestrator/scheduling/study_runner_test.cpp
  orchestrator/scheduling/study_share_test.cpp
  orchestrator/scheduling/task_progress_test.cpp
  orchestrator/store/database_queries_test.cpp
  orchestrator/store/results_store_test.cpp
  orchestrator/study/case_file_test.cpp
  orchestrator/study/quick_study_test.cpp
  orchestrator/study/stage_graph_test.cpp
  orchestrator/study/study_file_test.cpp
)
target_link_libraries(triax_tests PRIVATE orchestrator GTest::gtest GTest::gtest_main)
target_compile_definitions(triax_tests PRIVATE TRIAX_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  TRIAX_EXECUTABLE="$<TARGET_FILE:triax>" TRIAX_TEST_PROJECT_VERSION="${PROJECT_VERSION}"
  TRIAX_TEST_BUILD_TYPE="${CMAKE_BUILD_TYPE}")
add_dependencies(triax_tests triax)
gtest_discover_tests(triax_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 300)

# A study on a real one-node Slurm cluster (docs/cluster.md); skipped where Slurm is not installed,
# except under CI=true. Alone on the machine: its jobs need both cores.
add_test(NAME cluster.SlurmArrayStudyEqualsLocalRun
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cluster/slurm_study_test.sh $<TARGET_FILE:triax> ${PROJECT_SOURCE_DIR})
set_tests_properties(cluster.SlurmArrayStudyEqualsLocalRun PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 900 RUN_SERIAL TRUE)

# Fault injection (tests/fault/): a full disk, signals and malformed study files against `triax study
# run`; the results after each are compared with an uninterrupted run's, the case files by an
# independent HDF5 reader. Needs root to mount a small tmpfs (else it limits file sizes instead).
add_executable(hdf5_same_datasets fault/hdf5_same_datasets.cpp)
target_link_libraries(hdf5_same_datasets PRIVATE hdf5::hdf5)
add_test(NAME fault.FullDiskSignalsAndMalformedStudies
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/fault/fault_injection_test.sh $<TARGET_FILE:triax> ${PROJECT_SOURCE_DIR}
          $<TARGET_FILE:hdf5_same_datasets>)
set_tests_properties(fault.FullDiskSignalsAndMalformedStudies PROPERTIES TIMEOUT 1500)

# The ParaView recipe of docs/output-format.md run as written by pvpython under Xvfb. Skipped
# (exit 77) where pvpython or Xvfb is missing, a failure under CI=true: scripts/packages.txt
# installs both (python3-paraview, xvfb).
add_test(NAME interop.ParaViewRecipe
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/interop/paraview_recipe_test.sh $<TARGET_FILE:triax> ${PROJECT_SOURCE_DIR})
set_tests_properties(interop.ParaViewRecipe PROPERTIES TIMEOUT 300 SKIP_RETURN_CODE 77)

# Nothing tracked refers to material outside the repository: a user's clone has nothing beside it.
add_test(NAME project.SelfContained COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/project/self_contained_test.sh ${PROJECT_SOURCE_DIR})
# Every C++ file formatted as .clang-format says.
add_test(NAME project.Formatted COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/project/formatting_test.sh ${PROJECT_SOURCE_DIR})
# The README's two commands: the first builds only triax, the second everything; .ci/run runs it.
add_test(NAME project.ReadmeCommands COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/project/readme_commands_test.sh ${PROJECT_SOURCE_DIR})

if(TRIAX_BENCHMARKS)
  add_subdirectory(benchmarks)
endif()
