# The orchestrator library (study definitions, scheduling, store, fitting) and the `triax`
# command line. Sources are the .cpp files of the folders below, except the entry point.
file(GLOB_RECURSE TRIAX_ORCHESTRATOR_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
list(REMOVE_ITEM TRIAX_ORCHESTRATOR_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/cli/main.cpp)
add_library(orchestrator ${TRIAX_ORCHESTRATOR_SOURCES})
target_link_libraries(orchestrator PUBLIC engine SQLite::SQLite3 tomlplusplus::tomlplusplus)
target_compile_definitions(orchestrator PRIVATE
  TRIAX_VERSION="${PROJECT_VERSION}" TRIAX_BUILD_TYPE="${CMAKE_BUILD_TYPE}"
  TRIAX_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

add_executable(triax cli/main.cpp)
target_link_libraries(triax PRIVATE orchestrator)
