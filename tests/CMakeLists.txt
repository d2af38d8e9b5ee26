# GoogleTest suite mirroring the source tree: tests/engine/..., tests/orchestrator/...
find_package(GTest REQUIRED)
include(GoogleTest)
file(GLOB_RECURSE TRIAX_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
add_executable(triax_tests ${TRIAX_TEST_SOURCES})
target_link_libraries(triax_tests PRIVATE orchestrator GTest::gtest GTest::gtest_main)
target_compile_definitions(triax_tests PRIVATE TRIAX_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  TRIAX_EXECUTABLE="$<TARGET_FILE:triax>")
add_dependencies(triax_tests triax)
gtest_discover_tests(triax_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 300)

# A study on a real one-node Slurm cluster (docs/cluster.md); skipped where Slurm is not installed,
# except under CI=true. Alone on the machine: its jobs need both cores.
add_test(NAME cluster.SlurmArrayStudyEqualsLocalRun
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cluster/slurm_study_test.sh $<TARGET_FILE:triax> ${PROJECT_SOURCE_DIR})
set_tests_properties(cluster.SlurmArrayStudyEqualsLocalRun PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 900 RUN_SERIAL TRUE)

# Nothing tracked refers to material outside the repository: a user's clone has nothing beside it.
add_test(NAME project.SelfContained COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/project/self_contained_test.sh ${PROJECT_SOURCE_DIR})

if(TRIAX_BENCHMARKS)
  add_subdirectory(benchmarks)
endif()
