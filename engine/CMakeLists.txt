# The engine library: everything needed to run one DEM scene, one concept per folder (cell,
# contact, neighbour, dynamics, observables, io, ...; docs/engine.md has the map). Headers-only
# concepts (contact laws, the loop) have no sources here.
add_library(engine
  cell/periodic_cell.cpp
  core/content_hash.cpp
  core/parallel_ranges.cpp
  dynamics/blow_up.cpp
  dynamics/list_upkeep.cpp
  dynamics/thread_team.cpp
  dynamics/work_chunks.cpp
  io/case_output.cpp
  io/checkpoint_file.cpp
  io/hdf5_support.cpp
  io/packing_io.cpp
  io/xdmf_particles.cpp
  material/psd.cpp
  neighbour/verlet_list.cpp
  particles/packing.cpp
  protocol/case_description.cpp
  protocol/fidelity_presets.cpp
  protocol/generation.cpp
  protocol/preparation_target.cpp
  protocol/servo.cpp
  protocol/stage_loop.cpp
  protocol/stage_plan.cpp
  protocol/triaxial_run.cpp
)
target_include_directories(engine PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(engine PUBLIC Eigen3::Eigen TBB::tbb Threads::Threads fmt::fmt hdf5::hdf5_cpp hdf5::hdf5 triax_flags)
