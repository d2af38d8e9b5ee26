#pragma once
// A SimulationState in a checkpoint: one record per field, named "<prefix>/<field>", so that one
// file can hold several states (or a state beside the stage's own records).
#include <array>
#include <cstdint>
#include <string>
#include <string_view>
#include <type_traits>
#include <vector>

#include "engine/dynamics/simulation.h"
#include "engine/io/checkpoint_file.h"

namespace triax {

namespace checkpoint_detail {
inline std::string record_name(std::string_view prefix, std::string_view field) {
  std::string name(prefix);
  name += '/';
  name += field;
  return name;
}
}  // namespace checkpoint_detail

/// Fails to compile when SimulationState gains or loses a field, so that put_state and get_state
/// are brought up to date with it.
template <class History>
inline constexpr bool kStateFieldsCovered = sizeof(SimulationState<History>) ==
                                            4 * sizeof(Vec3) + 4 * sizeof(std::int64_t) + 3 * sizeof(double) +
                                                13 * sizeof(std::vector<History>);

template <class History>
void put_state(CheckpointWriter& writer, std::string_view prefix, const SimulationState<History>& state) {
  static_assert(std::is_trivially_copyable_v<History>, "a law's History must be trivially copyable to checkpoint");
  static_assert(kStateFieldsCovered<History>, "SimulationState changed: update put_state and get_state");
  const auto name = [&](std::string_view field) { return checkpoint_detail::record_name(prefix, field); };
  writer.put_value(name("cell_edges"), state.cell_edges);
  writer.put_value(name("true_strain_rates"), state.true_strain_rates);
  writer.put_value(name("last_deformation_rate"), state.last_deformation_rate);
  writer.put_value(name("reference_edges"), state.reference_edges);
  writer.put_value(name("step_count"), state.step_count);
  writer.put_value(name("time_origin"), state.time_origin);
  writer.put_value(name("time_origin_step"), state.time_origin_step);
  writer.put_value(name("clock_time_step"), state.clock_time_step);
  writer.put_value(name("rebuild_count"), state.rebuild_count);
  writer.put_value(name("broken_bonds"), state.broken_bonds);
  writer.put_value(name("list_range"), state.list_range);
  writer.put(name("scaled_position"), state.scaled_position);
  writer.put(name("image"), state.image);
  writer.put(name("radius"), state.radius);
  writer.put(name("mass"), state.mass);
  writer.put(name("velocity"), state.velocity);
  writer.put(name("angular_velocity"), state.angular_velocity);
  writer.put(name("force"), state.force);
  writer.put(name("original_index"), state.original_index);
  writer.put(name("reference_position"), state.reference_position);
  writer.put(name("row_begin"), state.row_begin);
  writer.put(name("second"), state.second);
  writer.put(name("shift"), state.shift);
  writer.put(name("history"), state.history);
}

/// The state saved under `prefix`; throws CheckpointError when a field is missing or was saved
/// with another element size (e.g. another law's History).
template <class History>
SimulationState<History> get_state(const CheckpointReader& reader, std::string_view prefix) {
  static_assert(std::is_trivially_copyable_v<History>, "a law's History must be trivially copyable to checkpoint");
  const auto name = [&](std::string_view field) { return checkpoint_detail::record_name(prefix, field); };
  SimulationState<History> state;
  state.cell_edges = reader.get_value<Vec3>(name("cell_edges"));
  state.true_strain_rates = reader.get_value<Vec3>(name("true_strain_rates"));
  state.last_deformation_rate = reader.get_value<Vec3>(name("last_deformation_rate"));
  state.reference_edges = reader.get_value<Vec3>(name("reference_edges"));
  state.step_count = reader.get_value<std::int64_t>(name("step_count"));
  // Checkpoints written before Δt could change within a run have no clock origin: t = step Δt.
  if (reader.has(name("time_origin"))) {
    state.time_origin = reader.get_value<double>(name("time_origin"));
    state.time_origin_step = reader.get_value<std::int64_t>(name("time_origin_step"));
    state.clock_time_step = reader.get_value<double>(name("clock_time_step"));
  }
  state.rebuild_count = reader.get_value<std::int64_t>(name("rebuild_count"));
  state.broken_bonds = reader.get_value<std::int64_t>(name("broken_bonds"));
  state.list_range = reader.get_value<double>(name("list_range"));
  state.scaled_position = reader.get<Vec3>(name("scaled_position"));
  // Checkpoints written before the images were counted have none: counted from there on.
  if (reader.has(name("image"))) state.image = reader.get<std::array<std::int32_t, 3>>(name("image"));
  state.radius = reader.get<double>(name("radius"));
  state.mass = reader.get<double>(name("mass"));
  state.velocity = reader.get<Vec3>(name("velocity"));
  // Checkpoints written before scenes could rotate have no angular velocities: a locked scene's.
  if (reader.has(name("angular_velocity"))) state.angular_velocity = reader.get<Vec3>(name("angular_velocity"));
  state.force = reader.get<Vec3>(name("force"));
  state.original_index = reader.get<std::uint32_t>(name("original_index"));
  state.reference_position = reader.get<Vec3>(name("reference_position"));
  state.row_begin = reader.get<std::uint32_t>(name("row_begin"));
  state.second = reader.get<std::uint32_t>(name("second"));
  state.shift = reader.get<ImageShift>(name("shift"));
  state.history = reader.get<History>(name("history"));
  return state;
}

}  // namespace triax
