# The engine library: everything needed to run one DEM scene. Sources are the .cpp files of the
# concept folders below (cell, contact, neighbour, dynamics, observables, io, ...).
file(GLOB_RECURSE TRIAX_ENGINE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(engine ${TRIAX_ENGINE_SOURCES})
target_include_directories(engine PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(engine
  PUBLIC Eigen3::Eigen TBB::tbb fmt::fmt ${HDF5_LIBRARIES} triax_flags
)
target_include_directories(engine SYSTEM PUBLIC ${HDF5_INCLUDE_DIRS})
target_compile_definitions(engine PUBLIC ${HDF5_DEFINITIONS})
