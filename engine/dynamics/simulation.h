#pragma once
// The DEM loop for one periodic scene and one contact law: the pair force loop (periodic images,
// affine relative velocity, action–reaction, the servo's sums) and leapfrog (velocity-Verlet
// equivalent) integration of the fluctuating velocities, and of the spheres' angular velocities
// in a scene whose rotations are free (the Rotation policy, rotation.h; locked by default: no
// angular state is compiled).
// Its parts live beside it, one concept per header (docs/engine.md has the map):
//   simulation_state.h  configuration and the state a checkpoint saves
//   particle_records.h  the hot per-particle records
//   pair_batch.h        one SIMD batch of pairs (geometry, the law, sums, pair forces)
//   work_chunks.h       the split of a step between threads and its prefetches
//   list_upkeep.h       when and how the neighbour list is rebuilt
//   blow_up.h           the bounds of a sane state and the diagnostics when one is left
//
// Determinism: the pair loop writes only per-pair slots; each particle then gathers its pair
// forces in a fixed order. No floating-point sum depends on how the work is split between
// threads, so the bits are the same on any thread count.
#include <algorithm>
#include <array>
#include <cmath>
#include <concepts>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <span>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include <fmt/format.h>

#include "engine/cell/periodic_cell.h"
#include "engine/contact/bond_break.h"
#include "engine/contact/contact_kinematics.h"
#include "engine/contact/contact_lanes.h"
#include "engine/core/lane_records.h"
#include "engine/core/lanes.h"
#include "engine/core/vec3.h"
#include "engine/dynamics/blow_up.h"
#include "engine/dynamics/list_upkeep.h"
#include "engine/dynamics/pair_batch.h"
#include "engine/dynamics/particle_records.h"
#include "engine/dynamics/rotation.h"
#include "engine/dynamics/simulation_state.h"
#include "engine/dynamics/thread_team.h"
#include "engine/dynamics/work_chunks.h"
#include "engine/material/material.h"
#include "engine/neighbour/verlet_list.h"
#include "engine/particles/packing.h"

namespace triax {

template <class Law>
concept LaneContactLaw = requires(const Law& law, const ContactGeometry<LaneReal>& contact,
                                  typename Law::template PairState<LaneReal>& state) {
  { law.template evaluate<LaneReal>(contact, state, 1.0) } -> std::same_as<ContactForce<LaneReal>>;
  { Law::kHasBonds } -> std::convertible_to<bool>;
};

/// The scene of one contact law: every law runs on SIMD lanes through its evaluate<LaneReal>
/// (docs/conventions.md, contact laws). `R` says whether the spheres rotate (rotation.h).
template <LaneContactLaw Law, Rotation R = Rotation::locked>
class Simulation {
  template <LaneContactLaw, Rotation>
  friend class Simulation;

 public:
  using History = typename Law::History;
  using State = SimulationState<History>;
  /// Laws whose pairs can hold a bond say so (kHasBonds): the loop then tracks the bonds' reach
  /// and collects their breaks (docs/model.md#cement-bond).
  static constexpr bool kCanBreak = Law::kHasBonds;
  /// Spheres carry an angular velocity and turn under their contact torques (docs/model.md#rotation).
  static constexpr bool kRotates = R == Rotation::free;

  Simulation(const Packing& packing, const Material& material, Law law, SimulationConfig config)
      : law_(law),
        config_(config),
        cell_(packing.cell_edges),
        team_(std::make_unique<ThreadTeam>(std::max(1, config.threads))),
        upkeep_(config.skin, config.candidate_skin) {
    if (!(config_.time_step > 0.0)) throw std::invalid_argument("time step must be positive");
    if (!(config_.skin > 0.0)) throw std::invalid_argument("neighbour skin must be positive");
    const std::size_t n = packing.size();
    if (packing.positions.size() != n) throw std::invalid_argument("packing: positions and radii differ in count");
    for (std::size_t i = 0; i < n; ++i)
      if (!std::isfinite(norm2(packing.positions[i])) ||
          (!packing.velocities.empty() && !std::isfinite(norm2(packing.velocities[i]))))
        throw std::invalid_argument(fmt::format("particle {} has a non-finite position or velocity", i));
    std::vector<Vec3> scaled(n);
    for (std::size_t i = 0; i < n; ++i) scaled[i] = wrap(to_scaled(packing.positions[i]));
    max_radius_ = max_radius(packing);
    min_radius_ = min_radius(packing);
    cell_.require_thickness(interaction_range());

    std::vector<std::uint32_t> order(n);
    for (std::uint32_t i = 0; i < n; ++i) order[i] = i;
    if (config_.spatial_sort) order = spatial_order(scaled, cell_.edges(), interaction_range());

    position_.resize(n);
    velocity_.resize(n);
    force_.assign(n, Vec3{});
    image_.assign(n, {0, 0, 0});
    inverse_mass_.resize(n);
    original_index_ = order;
    for (std::size_t k = 0; k < n; ++k) {
      const std::uint32_t i = order[k];
      const double r = packing.radii[i];
      if (!(r > 0.0)) throw std::invalid_argument(fmt::format("particle {} has radius {} m; must be > 0", i, r));
      const double m = material.sphere_mass(r);
      position_[k] = {scaled[i].x, scaled[i].y, scaled[i].z, r};
      velocity_[k] = {packing.velocities.empty() ? Vec3{} : packing.velocities[i], m};
      inverse_mass_[k] = 1.0 / m;
    }
    if constexpr (kRotates) {
      spin_.resize(n);
      for (std::size_t k = 0; k < n; ++k)
        spin_[k] = {Vec3{}, 1.0 / sphere_moment_of_inertia(velocity_[k].mass, position_[k].radius)};
    }
    rebuild();
  }

  /// Continues a saved state (a checkpoint): the run goes on with the same bits.
  Simulation(const State& state, Law law, SimulationConfig config)
      : law_(law),
        config_(config),
        cell_(state.cell_edges),
        team_(std::make_unique<ThreadTeam>(std::max(1, config.threads))),
        upkeep_(config.skin, config.candidate_skin) {
    restore(state);
  }

  /// The state with every pair's history converted to another law's: `convert(old_history,
  /// overlap_m, effective_radius_m)` returns the new history (e.g. the bonding event, which
  /// bonds the touching pairs). The neighbour list is rebuilt for the new law's reach.
  template <class FromLaw, class Convert>
  Simulation(const Simulation<FromLaw, R>& from, Law law, Convert&& convert)
      : law_(law),
        config_(from.config_),
        blow_up_(from.blow_up_),
        cell_(from.cell_.edges()),
        team_(std::make_unique<ThreadTeam>(std::max(1, from.config_.threads))),
        upkeep_(from.config_.skin, from.config_.candidate_skin) {
    const auto old = from.state();
    State state;
    state.cell_edges = old.cell_edges;
    state.true_strain_rates = old.true_strain_rates;
    state.last_deformation_rate = old.last_deformation_rate;
    state.reference_edges = old.reference_edges;
    state.step_count = old.step_count;
    state.time_origin = old.time_origin;
    state.time_origin_step = old.time_origin_step;
    state.clock_time_step = old.clock_time_step;
    state.rebuild_count = old.rebuild_count;
    state.list_range = old.list_range;
    state.scaled_position = old.scaled_position;
    state.image = old.image;
    state.radius = old.radius;
    state.mass = old.mass;
    state.velocity = old.velocity;
    state.angular_velocity = old.angular_velocity;
    state.force = old.force;
    state.original_index = old.original_index;
    state.reference_position = old.reference_position;
    state.row_begin = old.row_begin;
    state.second = old.second;
    state.shift = old.shift;
    state.history.resize(old.history.size());
    restore_geometry_only(state);
    for (std::size_t i = 0; i < size(); ++i) {
      for (std::uint32_t p = list().row_begin(i); p < list().row_begin(i + 1); ++p) {
        const std::uint32_t j = list().second(p);
        const double overlap = position_[i].radius + position_[j].radius - norm(branch(i, p));
        state.history[p] = convert(old.history[p], overlap, effective_radius(position_[i].radius, position_[j].radius));
      }
    }
    restore(state);
    rebuild();
  }

  /// A copy of everything needed to continue with identical bits.
  [[nodiscard]] State state() const {
    State s;
    s.cell_edges = cell_.edges();
    s.true_strain_rates = cell_.true_strain_rates();
    s.last_deformation_rate = last_deformation_rate_;
    s.reference_edges = upkeep_.reference_edges();
    s.step_count = step_count_;
    s.time_origin = time_origin_;
    s.time_origin_step = time_origin_step_;
    s.clock_time_step = config_.time_step;
    s.rebuild_count = upkeep_.rebuild_count();
    s.broken_bonds = broken_bonds_;
    s.list_range = upkeep_.list_range();
    const std::size_t n = size();
    s.scaled_position.resize(n);
    s.radius.resize(n);
    s.mass.resize(n);
    s.velocity.resize(n);
    s.image = image_;
    for (std::size_t i = 0; i < n; ++i) {
      s.scaled_position[i] = {position_[i].x, position_[i].y, position_[i].z};
      s.radius[i] = position_[i].radius;
      s.mass[i] = velocity_[i].mass;
      s.velocity[i] = velocity_[i].velocity;
    }
    if constexpr (kRotates) {
      s.angular_velocity.resize(n);
      for (std::size_t i = 0; i < n; ++i) s.angular_velocity[i] = spin_[i].angular_velocity;
    }
    s.force = force_;
    s.original_index = original_index_;
    s.reference_position = upkeep_.reference_positions();
    s.row_begin = list().row_begins();
    s.second = list().seconds();
    s.shift = list().shifts();
    s.history = history_;
    return s;
  }

  // ---- driving ---------------------------------------------------------------------------------
  /// True strain rates of the cell, compression positive, 1/s.
  void set_true_strain_rates(const Vec3& rates) { cell_.set_true_strain_rates(rates); }
  void set_law(const Law& law) { law_ = law; }
  [[nodiscard]] const Law& law() const { return law_; }
  [[nodiscard]] double time_step() const { return config_.time_step; }
  /// Δt from the next step on, s; the time so far is kept (time()).
  void set_time_step(double time_step) {
    if (!(time_step > 0.0)) throw std::invalid_argument("time step must be positive");
    if (time_step == config_.time_step) return;
    time_origin_ = time();
    time_origin_step_ = step_count_;
    config_.time_step = time_step;
  }
  /// Where a step throws NumericalBlowUp (defaults: BlowUpBounds{}).
  void set_blow_up_bounds(const BlowUpBounds& bounds) { blow_up_ = bounds; }
  [[nodiscard]] const BlowUpBounds& blow_up_bounds() const { return blow_up_; }

  /// Worker threads of this scene from now on (≥ 1). The results do not depend on it.
  void set_threads(int threads) {
    threads = std::max(1, threads);
    if (threads == config_.threads) return;
    config_.threads = threads;
    team_.reset();  // its threads joined before the new team's start
    team_ = std::make_unique<ThreadTeam>(threads);
    plan_work();
  }
  [[nodiscard]] int threads() const { return config_.threads; }

  void run(std::int64_t steps) {
    for (std::int64_t s = 0; s < steps; ++s) advance_one_step();
  }
  void step() { run(1); }

  // ---- state -------------------------------------------------------------------------------
  [[nodiscard]] std::size_t size() const { return position_.size(); }
  [[nodiscard]] const PeriodicCell& cell() const { return cell_; }
  [[nodiscard]] std::int64_t step_count() const { return step_count_; }
  /// Simulated time, s
  [[nodiscard]] double time() const {
    return time_origin_ + static_cast<double>(step_count_ - time_origin_step_) * config_.time_step;
  }
  [[nodiscard]] std::int64_t rebuild_count() const { return upkeep_.rebuild_count(); }
  /// Searches of the bins for the candidate list since construction (not checkpointed).
  [[nodiscard]] std::int64_t candidate_build_count() const { return upkeep_.candidate_build_count(); }
  /// Real position in [0, L), m
  [[nodiscard]] Vec3 position(std::size_t i) const { return hadamard(wrap(scaled(i)), cell_.edges()); }
  /// The cell edges particle i has crossed since the scene began, per axis (H5MD image): its
  /// unwrapped position is position(i) + image(i) · edges.
  [[nodiscard]] std::array<std::int32_t, 3> image(std::size_t i) const {
    std::array<std::int32_t, 3> out = image_[i];
    const Vec3 s = scaled(i);
    for (int k = 0; k < 3; ++k) out[k] += image_offset(s[k]);
    return out;
  }
  [[nodiscard]] Vec3 scaled(std::size_t i) const { return {position_[i].x, position_[i].y, position_[i].z}; }
  [[nodiscard]] double radius(std::size_t i) const { return position_[i].radius; }
  /// Fluctuating velocity (affine field removed) at the last half step, m/s
  [[nodiscard]] Vec3 velocity(std::size_t i) const { return velocity_[i].velocity; }
  [[nodiscard]] double mass(std::size_t i) const { return velocity_[i].mass; }
  /// Angular velocity ω at the last half step, rad/s; zero in a scene whose rotations are locked.
  [[nodiscard]] Vec3 angular_velocity(std::size_t i) const {
    if constexpr (kRotates) return spin_[i].angular_velocity;
    return Vec3{};
  }
  /// Moment of inertia of a solid sphere, (2/5) m r², kg·m²
  [[nodiscard]] double moment_of_inertia(std::size_t i) const {
    return sphere_moment_of_inertia(velocity_[i].mass, position_[i].radius);
  }
  /// Net force (elastic + damping) of the last step, N
  [[nodiscard]] const Vec3& force(std::size_t i) const { return force_[i]; }
  /// Index of particle i in the packing it was built from.
  [[nodiscard]] std::uint32_t original_index(std::size_t i) const { return original_index_[i]; }
  [[nodiscard]] const VerletList& neighbours() const { return list(); }
  [[nodiscard]] const std::vector<History>& histories() const { return history_; }
  [[nodiscard]] std::vector<History>& histories() { return history_; }
  /// Breaks recorded since the last call (moved out), for laws whose bonds break.
  std::vector<BondBreak> take_breaks() { return std::exchange(breaks_, {}); }
  /// Bonds broken since the bonding event.
  [[nodiscard]] std::int64_t broken_bond_count() const { return broken_bonds_; }

  /// Diagonal of the contact stress at the last force evaluation (σxx, σyy, σzz), Pa,
  /// compression positive — what the servo reads every step.
  [[nodiscard]] const Vec3& contact_stress() const { return contact_stress_; }
  /// Affine stiffness dσkk/dεkk ≈ (1/V) Σ kn (n_k l_k)² at the last force evaluation, Pa.
  [[nodiscard]] const Vec3& affine_stiffness() const { return affine_stiffness_; }
  [[nodiscard]] double interaction_range() const { return 2.0 * max_radius_ + config_.skin; }

  /// Branch vector l from i to the listed image of j, for pair index p of the list, m.
  [[nodiscard]] Vec3 branch(std::size_t i, std::size_t p) const {
    const std::uint32_t j = list().second(p);
    const ImageShift& s = list().shift(p);
    const Vec3 d{position_[j].x - position_[i].x + s.x, position_[j].y - position_[i].y + s.y,
                 position_[j].z - position_[i].z + s.z};
    return hadamard(d, cell_.edges());
  }

  /// Calls visit(i, j, pair_index, branch, overlap, history) for every listed pair.
  template <class Visit>
  void for_each_pair(Visit&& visit) const {
    for (std::size_t i = 0; i < size(); ++i) {
      for (std::uint32_t p = list().row_begin(i); p < list().row_begin(i + 1); ++p) {
        const Vec3 l = branch(i, p);
        const std::uint32_t j = list().second(p);
        const double overlap = position_[i].radius + position_[j].radius - norm(l);
        visit(i, j, p, l, overlap, history_[p]);
      }
    }
  }

  /// A packing of the current state, in the original particle order.
  [[nodiscard]] Packing packing() const {
    Packing out;
    out.cell_edges = cell_.edges();
    const std::size_t n = size();
    out.positions.resize(n);
    out.radii.resize(n);
    out.velocities.resize(n);
    out.images.resize(n);
    for (std::size_t k = 0; k < n; ++k) {
      const std::uint32_t i = original_index_[k];
      out.positions[i] = position(k);
      out.radii[i] = radius(k);
      out.velocities[i] = velocity(k);
      out.images[i] = image(k);
    }
    return out;
  }

  /// Rebuilds the neighbour list now, keeping every listed pair's history.
  void rebuild() { rebuild_list(); }

 private:
  /// Particles, cell and list from a state, histories left as they are.
  void restore_geometry_only(const State& s) {
    const std::size_t n = s.radius.size();
    if (s.scaled_position.size() != n || s.mass.size() != n || s.velocity.size() != n || s.original_index.size() != n ||
        s.reference_position.size() != n || s.row_begin.size() != n + 1)
      throw std::invalid_argument("simulation state: particle arrays differ in length");
    cell_ = PeriodicCell(s.cell_edges);
    cell_.set_true_strain_rates(s.true_strain_rates);
    last_deformation_rate_ = s.last_deformation_rate;
    step_count_ = s.step_count;
    time_origin_ = s.time_origin;
    time_origin_step_ = s.time_origin_step;
    if (s.clock_time_step > 0.0 && s.clock_time_step != config_.time_step) {  // the state's time, on at this Δt
      time_origin_ += static_cast<double>(s.step_count - s.time_origin_step) * s.clock_time_step;
      time_origin_step_ = s.step_count;
    }
    broken_bonds_ = s.broken_bonds;
    if (!s.image.empty() && s.image.size() != n)
      throw std::invalid_argument("simulation state: images differ from the particles in count");
    image_ = s.image.empty() ? std::vector<std::array<std::int32_t, 3>>(n, {0, 0, 0}) : s.image;
    position_.resize(n);
    velocity_.resize(n);
    inverse_mass_.resize(n);
    max_radius_ = 0.0;
    min_radius_ = HUGE_VAL;
    for (std::size_t i = 0; i < n; ++i) {
      if (!std::isfinite(norm2(s.scaled_position[i])) || !std::isfinite(norm2(s.velocity[i])))
        throw std::invalid_argument(
            fmt::format("simulation state: particle {} has a non-finite position or velocity", s.original_index[i]));
      position_[i] = {s.scaled_position[i].x, s.scaled_position[i].y, s.scaled_position[i].z, s.radius[i]};
      velocity_[i] = {s.velocity[i], s.mass[i]};
      inverse_mass_[i] = 1.0 / s.mass[i];
      max_radius_ = std::max(max_radius_, s.radius[i]);
      min_radius_ = std::min(min_radius_, s.radius[i]);
    }
    force_ = s.force.size() == n ? s.force : std::vector<Vec3>(n, Vec3{});
    if constexpr (kRotates) {
      // A state saved with rotations locked (no angular velocities) starts from rest.
      if (!s.angular_velocity.empty() && s.angular_velocity.size() != n)
        throw std::invalid_argument("simulation state: angular velocities differ from the particles in count");
      spin_.resize(n);
      for (std::size_t i = 0; i < n; ++i) {
        const Vec3 w = s.angular_velocity.empty() ? Vec3{} : s.angular_velocity[i];
        if (!std::isfinite(norm2(w)))
          throw std::invalid_argument(
              fmt::format("simulation state: particle {} has a non-finite angular velocity", s.original_index[i]));
        spin_[i] = {w, 1.0 / sphere_moment_of_inertia(s.mass[i], s.radius[i])};
      }
    }
    original_index_ = s.original_index;
    upkeep_.restore(s.row_begin, s.second, s.shift, s.reference_position, s.reference_edges, s.list_range,
                    s.rebuild_count);
    cell_.require_thickness(interaction_range());
  }

  void restore(const State& s) {
    restore_geometry_only(s);
    if (s.history.size() != list().pair_count())
      throw std::invalid_argument("simulation state: histories differ from the neighbour list in length");
    history_ = s.history;
    prepare_pairs();
  }

  [[nodiscard]] const VerletList& list() const { return upkeep_.list(); }
  [[nodiscard]] Vec3 to_scaled(const Vec3& x) const {
    const Vec3& l = cell_.edges();
    return {x.x / l.x, x.y / l.y, x.z / l.z};
  }
  static Vec3 wrap(Vec3 s) {
    for (int k = 0; k < 3; ++k) {
      s[k] -= std::floor(s[k]);
      if (s[k] >= 1.0) s[k] = 0.0;
    }
    return s;
  }
  /// The edges wrap() moves a scaled coordinate across: floor(s), one more where s − floor(s)
  /// rounds to 1 and wrap() sets it to 0.
  static std::int32_t image_offset(double s) {
    const double whole = std::floor(s);
    return static_cast<std::int32_t>(whole) + (s - whole >= 1.0 ? 1 : 0);
  }

  void advance_one_step() {
    compute_pair_forces_on_lanes();
    integrate();
    ++step_count_;
    if (upkeep_.needs_rebuild(cell_.edges())) rebuild_list();
  }

  /// The sums of one block of pair batches, for the servo: diagonal of Σ f ⊗ l (N·m) and of
  /// Σ kn (n ⊗ l)² (N·m, the affine stiffness times V).
  struct BlockSums {
    double stress[3] = {0.0, 0.0, 0.0};
    double stiffness[3] = {0.0, 0.0, 0.0};
    std::int64_t breaks = 0;
    bool beyond_overlap_bound = false;  ///< a pair's α/(Ri+Rj) is beyond the bound or not finite
  };

  /// Lanes over consecutive pairs of the list, kLanes at a time (pair_batch.h).
  void compute_pair_forces_on_lanes() {
    const PairLoopInputs<History> in{position_.data(),
                                     velocity_.data(),
                                     pair_first_.data(),
                                     pair_second_.data(),
                                     {pair_shift_[0].data(), pair_shift_[1].data(), pair_shift_[2].data()},
                                     pair_effective_radius_.data(),
                                     pair_effective_mass_.data(),
                                     pair_sum_radii_.data(),
                                     history_.data(),
                                     pair_force_.data(),
                                     spin_.data(),
                                     pair_torque_.data(),
                                     cell_.edges(),
                                     last_deformation_rate_,
                                     config_.time_step,
                                     blow_up_.overlap_ratio};
    const Law law = law_;
    const std::size_t pairs = list().pair_count();
    const std::size_t batches = (pairs + kLanes - 1) / kLanes;
    parallel_blocks(batches, [&](std::size_t begin, std::size_t end, BlockSums& sums) {
      LaneSums lanes;
      for (std::size_t b = begin; b < end; ++b)
        evaluate_batch<R>(b * kLanes, static_cast<int>(std::min<std::size_t>(kLanes, pairs - b * kLanes)), law, in,
                          lanes);
      for (int d = 0; d < 3; ++d) {
        sums.stress[d] = stdx::reduce(lanes.stress[d]);
        sums.stiffness[d] = stdx::reduce(lanes.stiffness[d]);
      }
      sums.breaks = lanes.breaks;
      sums.beyond_overlap_bound = stdx::any_of(lanes.beyond_overlap_bound);
    });
    for (const BlockSums& sums : block_sums_)
      if (sums.beyond_overlap_bound) throw_overlap_blow_up(blow_up_scene());
  }

  void integrate() {
    const double dt = config_.time_step;
    cell_.advance(0.5 * dt);
    const Vec3 mid_edges = cell_.edges();
    cell_.advance(0.5 * dt);
    const Vec3 inverse_mid{dt / mid_edges.x, dt / mid_edges.y, dt / mid_edges.z};
    last_deformation_rate_ = cell_.deformation_rate();
    const std::uint32_t* incidence_begin = incidence_begin_.data();
    const std::uint32_t* incidence = incidence_.data();
    const Vec3* pair_force = pair_force_.data();
    [[maybe_unused]] const Vec3* pair_torque = pair_torque_.data();
    [[maybe_unused]] SpinInertia* spin = spin_.data();
    auto* pos = position_.data();
    auto* vel = velocity_.data();
    Vec3* force = force_.data();
    const double* inverse_mass = inverse_mass_.data();
    const Vec3* reference = upkeep_.reference_positions().data();
    const Vec3 edges = cell_.edges();
    const double* pair_force_doubles = reinterpret_cast<const double*>(pair_force);
    displacement_chunk_max_.resize(chunks_.size());
    // Displacement bound for the rebuild check: max over particles of |L ⊙ (s − s_ref)|².
    for_each_chunk([&](std::size_t c) {
      const WorkChunk& chunk = chunks_[c];
      Transfers::Cursor asked;
      const auto ask_before = [&](std::size_t unit) {
        chunk.integration.ask_before(
            unit, asked,
            [&](std::uint32_t line) { __builtin_prefetch(pair_force_doubles + kDoublesPerLine * line, 0, 3); },
            [&](std::uint32_t i) {
              __builtin_prefetch(pos + i, 1, 3);
              __builtin_prefetch(vel + i, 1, 3);
            });
      };
      // Register copies: the stores below could alias the captured locals otherwise.
      const double step = dt;
      const Vec3 to_scaled = inverse_mid, cell = edges;
      double max2 = 0.0;
      const auto integrate_one = [&](std::size_t i) {
        Vec3 f = force[i] = gather(i, incidence_begin, incidence, pair_force);
        VelocityMass& v = vel[i];
        v.velocity += f * (inverse_mass[i] * step);
        if constexpr (kRotates) {
          SpinInertia& w = spin[i];
          w.angular_velocity += gather_torque(i, incidence_begin, incidence, pair_torque) * (w.inverse_inertia * step);
        }
        PositionRadius& x = pos[i];
        x.x += v.velocity.x * to_scaled.x;
        x.y += v.velocity.y * to_scaled.y;
        x.z += v.velocity.z * to_scaled.z;
        const Vec3 d{(x.x - reference[i].x) * cell.x, (x.y - reference[i].y) * cell.y, (x.z - reference[i].z) * cell.z};
        max2 = std::max(max2, norm2(d));
      };
      LaneReal lanes_max2(0.0);
      for (std::size_t u = 0; u < chunk.spans(); ++u) {
        ask_before(u);
        const auto [begin, end] = chunk.span(u);
        std::size_t i = begin;
        if constexpr (!kRotates) {
          // Whole lane groups on lanes, the particles of a span before and after them one by one.
          for (; i < end && i % kLanes != 0; ++i) integrate_one(i);
          for (; i + kLanes <= end; i += kLanes)
            lanes_max2 = maximum(lanes_max2, integrate_lanes(i, step, to_scaled, cell, reference));
        }
        for (; i < end; ++i) integrate_one(i);
      }
      for (int k = 0; k < kLanes; ++k) max2 = std::max(max2, double(lanes_max2[k]));
      displacement_chunk_max_[c] = max2;
    });
    const double max_displacement2 = *std::max_element(displacement_chunk_max_.begin(), displacement_chunk_max_.end());
    upkeep_.set_max_displacement2(max_displacement2);
    // Blow-up watch (BlowUpBounds::step_displacement_ratio). A NaN position is not seen by the
    // max: the next force evaluation's overlap check catches it.
    const double limit = 0.5 * config_.skin + blow_up_.step_displacement_ratio * min_radius_;
    if (!std::isfinite(max_displacement2) || !(max_displacement2 <= limit * limit)) throw_step_blow_up(blow_up_scene());
  }

  /// What the blow-up diagnostics read (cold: only after a check of the loop has fired).
  [[nodiscard]] BlowUpScene blow_up_scene() const {
    return {step_count_ + 1, config_.time_step, blow_up_, position_,     velocity_,
            force_,          original_index_,   &list(),  cell_.edges(), min_radius_};
  }

  /// The force on i: its rows' pair forces added, then its columns' subtracted, in the order of
  /// the list. Entries run in groups of kGatherWidth with a fixed trip count inside, so the loop
  /// branches once per group rather than once per pair (padding entries subtract the zero slot,
  /// which leaves every bit of f as it is).
  Vec3 gather(std::size_t i, const std::uint32_t* incidence_begin, const std::uint32_t* incidence,
              const Vec3* pair_force) const {
    static constexpr double kSign[2] = {1.0, -1.0};
    Vec3 f{};
    for (std::uint32_t k = incidence_begin[i]; k < incidence_begin[i + 1]; k += kGatherWidth)
      for (std::uint32_t u = 0; u < kGatherWidth; ++u) {
        const std::uint32_t entry = incidence[k + u];
        f += pair_force[entry >> 1] * kSign[entry & 1];  // f + (−F) is f − F, bit for bit
      }
    return f;
  }

  /// integrate() for the kLanes particles from i (a multiple of kLanes), one per lane: each lane
  /// gathers its particle's entries in the order of gather() (lane_incidence_: the same entries,
  /// then zero-slot padding up to the group's longest) and takes the same leapfrog operations, so
  /// every particle gets the bits it gets alone. Returns the lanes' |L ⊙ (s − s_ref)|².
  [[gnu::always_inline]] LaneReal integrate_lanes(std::size_t i, double step, const Vec3& to_scaled, const Vec3& cell,
                                                  const Vec3* reference) {
    const std::uint32_t* entries = lane_incidence_.data() + lane_incidence_begin_[i / kLanes];
    const std::uint32_t* entries_end = lane_incidence_.data() + lane_incidence_begin_[i / kLanes + 1];
    const double* pair_force = reinterpret_cast<const double*>(pair_force_.data());
    LaneReal fx(0.0), fy(0.0), fz(0.0);
    for (; entries != entries_end; entries += kLanes) {
      std::array<const double*, kLanes> at;
      for (int k = 0; k < kLanes; ++k) at[k] = pair_force + kDoublesPerForce * (entries[k] >> 1);
      const std::array<LaneReal, 4> pair = load_transposed4(at);  // F; the fourth double is not used
      const LaneReal sign = entry_signs(entries);                 // f + (−F) is f − F, bit for bit
      fx = fx + pair[0] * sign;
      fy = fy + pair[1] * sign;
      fz = fz + pair[2] * sign;
    }
    double* net_force = reinterpret_cast<double*>(force_.data() + i);
    if (!store_records3(net_force, kLanes, fx, fy, fz)) store_strided<3>(net_force, 3, kLanes, {fx, fy, fz});
    double* velocity = reinterpret_cast<double*>(velocity_.data() + i);
    std::array<LaneReal, 4> v = load_records4(velocity, kLanes);
    const LaneReal kick = LaneReal(inverse_mass_.data() + i, stdx::element_aligned) * LaneReal(step);
    v[0] = v[0] + fx * kick;
    v[1] = v[1] + fy * kick;
    v[2] = v[2] + fz * kick;
    if (!store_records4(velocity, kLanes, v[0], v[1], v[2], v[3])) store_strided<4>(velocity, 4, kLanes, v);
    double* position = reinterpret_cast<double*>(position_.data() + i);
    std::array<LaneReal, 4> x = load_records4(position, kLanes);
    x[0] = x[0] + v[0] * LaneReal(to_scaled.x);
    x[1] = x[1] + v[1] * LaneReal(to_scaled.y);
    x[2] = x[2] + v[2] * LaneReal(to_scaled.z);
    if (!store_records4(position, kLanes, x[0], x[1], x[2], x[3])) store_strided<4>(position, 4, kLanes, x);
    const std::array<LaneReal, 3> from = load_records3(reinterpret_cast<const double*>(reference + i));
    const LaneReal dx = (x[0] - from[0]) * LaneReal(cell.x), dy = (x[1] - from[1]) * LaneReal(cell.y);
    const LaneReal dz = (x[2] - from[2]) * LaneReal(cell.z);
    return dx * dx + dy * dy + dz * dz;
  }

  /// The torque on i (Rotation::free): the torque slots of its entries, in the order of the list
  /// (entry 2p is pair p's torque on its first particle, 2p + 1 on its second; padding entries
  /// read the last slot, zero).
  Vec3 gather_torque(std::size_t i, const std::uint32_t* incidence_begin, const std::uint32_t* incidence,
                     const Vec3* pair_torque) const {
    Vec3 t{};
    for (std::uint32_t k = incidence_begin[i]; k < incidence_begin[i + 1]; k += kGatherWidth)
      for (std::uint32_t u = 0; u < kGatherWidth; ++u) t += pair_torque[incidence[k + u]];
    return t;
  }

  void rebuild_list() {
    cell_.require_thickness(interaction_range());
    const std::size_t n = size();
    // Buffers kept from the last rebuild (no allocation, no fresh pages): the new reference
    // positions are written into the upkeep's spare buffer, which then becomes the reference.
    std::vector<Vec3>& scaled_positions = upkeep_.next_positions();
    std::vector<double>& radii = upkeep_.next_radii();
    scaled_positions.resize(n);
    radii.resize(n);
    for_ranges(n, [&](std::size_t begin, std::size_t end) {
      for (std::size_t i = begin; i < end; ++i) {
        const Vec3 unwrapped{position_[i].x, position_[i].y, position_[i].z};
        for (int k = 0; k < 3; ++k) image_[i][k] += image_offset(unwrapped[k]);
        const Vec3 s = wrap(unwrapped);
        position_[i].x = s.x;
        position_[i].y = s.y;
        position_[i].z = s.z;
        scaled_positions[i] = s;
        radii[i] = position_[i].radius;
      }
    });
    double reach = 0.0;
    if constexpr (kCanBreak) {
      reach = team_->max_over(history_.size(), kRangeGrain, [&](std::size_t p) { return Law::reach(history_[p]); });
    }
    upkeep_.rebuild(cell_.edges(), max_radius_, reach, *team_);
    // Every listed pair keeps its history; a new pair starts from History{}.
    const std::vector<std::int64_t>& from = upkeep_.history_source();
    std::vector<History>& next_history = spare_history_;
    next_history.resize(list().pair_count());
    for_ranges(from.size(), [&](std::size_t begin, std::size_t end) {
      for (std::size_t p = begin; p < end; ++p)
        next_history[p] = from[p] >= 0 ? history_[static_cast<std::size_t>(from[p])] : History{};
    });
    std::swap(history_, next_history);
    prepare_pairs();
  }

  /// Calls body(c) for every chunk c at once, chunk c on team member c (ThreadTeam::run).
  template <class Body>
  void for_each_chunk(const Body& body) {
    team_->run(static_cast<int>(chunks_.size()), [&](int c) { body(static_cast<std::size_t>(c)); });
  }

  /// Calls body(begin, end) on the ranges of kRangeGrain elements of [0, n) on the team, for
  /// loops whose results do not depend on the split (element-wise work).
  static constexpr std::size_t kRangeGrain = 1024;
  template <class Body>
  void for_ranges(std::size_t n, const Body& body) {
    team_->for_ranges(n, kRangeGrain, body);
  }

  /// Per-pair constants and force slots for the current list.
  void prepare_pairs() {
    const std::size_t n = size();
    const std::size_t pairs = list().pair_count();
    // Lane arrays are padded to whole batches with copies of the last pair (read, never written).
    const std::size_t padded = (pairs + kLanes - 1) / kLanes * kLanes;
    pair_first_.resize(padded);
    pair_second_.resize(padded);
    for (auto& axis : pair_shift_) axis.resize(padded);
    pair_effective_radius_.resize(padded);
    pair_effective_mass_.resize(padded);
    pair_sum_radii_.resize(padded);
    for_ranges(n, [&](std::size_t begin, std::size_t end) {
      for (std::size_t i = begin; i < end; ++i) {
        for (std::uint32_t p = list().row_begin(i); p < list().row_begin(i + 1); ++p) {
          const std::uint32_t j = list().second(p);
          pair_first_[p] = static_cast<std::uint32_t>(i);
          pair_second_[p] = j;
          const ImageShift& shift = list().shift(p);
          pair_shift_[0][p] = shift.x;
          pair_shift_[1][p] = shift.y;
          pair_shift_[2][p] = shift.z;
          pair_effective_radius_[p] = effective_radius(position_[i].radius, position_[j].radius);
          pair_effective_mass_[p] = effective_mass(velocity_[i].mass, velocity_[j].mass);
          pair_sum_radii_[p] = position_[i].radius + position_[j].radius;
        }
      }
    });
    for (std::size_t p = pairs; p < padded; ++p) {
      const std::size_t last = pairs > 0 ? pairs - 1 : 0;
      pair_first_[p] = pairs > 0 ? pair_first_[last] : 0;
      pair_second_[p] = pairs > 0 ? pair_second_[last] : 0;
      for (auto& axis : pair_shift_) axis[p] = pairs > 0 ? axis[last] : 0.0;
      pair_effective_radius_[p] = pairs > 0 ? pair_effective_radius_[last] : 1.0;
      pair_effective_mass_[p] = pairs > 0 ? pair_effective_mass_[last] : 1.0;
      pair_sum_radii_[p] = pairs > 0 ? pair_sum_radii_[last] : 0.0;
    }
    plan_work();
  }

  /// The split of a step between the team's members (work_chunks.h) and what depends on it: the
  /// pair-force slots, with the exports, and the gather's entries.
  void plan_work() {
    const std::size_t pairs = list().pair_count();
    // Slot `pairs` stays zero (the gather's padding), `pairs + 1` keeps the lanes' 32-byte loads
    // of it (integrate_lanes) inside the array; the exports follow, and one more such slot.
    const std::size_t slots =
        plan_chunks(chunks_, config_.threads, list(), pair_first_, pair_second_, pairs + 2, export_slot_, *team_) + 1;
    // Each step's pair phase writes every pair's slot and every export slot before the gather
    // reads it: only the zero slot needs clearing (clearing the whole array pulled its lines to
    // this core, and the pair phase then pulled half of them back).
    pair_force_.resize(slots);
    pair_force_[pairs] = Vec3{};
    if constexpr (kRotates) {
      pair_torque_.resize(2 * slots);  // two per slot: on first, on second
      pair_torque_[2 * pairs] = pair_torque_[2 * pairs + 1] = Vec3{};
    }
    build_incidence();
  }

  /// Entries of the gather: per particle its row pairs as 2s, then its column pairs as 2s + 1, s
  /// the pair's slot (its export slot if it has one), padded with 2·zero_slot + 1 to a multiple
  /// of kGatherWidth.
  static constexpr std::uint32_t kGatherWidth = 4;
  void build_incidence() {
    const std::size_t n = size();
    const std::uint32_t zero_entry = static_cast<std::uint32_t>(2 * list().pair_count() + 1);
    const std::uint32_t* export_slot = export_slot_.data();
    const auto row_entry = [&](std::uint32_t p) { return 2 * (export_slot[p] != kNoExport ? export_slot[p] : p); };
    const auto column_entry = [&](std::uint32_t p) { return row_entry(p) + 1; };
    const std::uint32_t* row = list().row_begins().data();
    const std::uint32_t* column_begin = list().column_begin_data();
    const std::uint32_t* column = list().column_pair_data();
    incidence_begin_.resize(n + 1);
    incidence_begin_[0] = 0;
    for (std::size_t i = 0; i < n; ++i) {
      const std::uint32_t count = (row[i + 1] - row[i]) + (column_begin[i + 1] - column_begin[i]);
      incidence_begin_[i + 1] = incidence_begin_[i] + (count + kGatherWidth - 1) / kGatherWidth * kGatherWidth;
    }
    incidence_.resize(incidence_begin_[n]);
    // The same entries lane by lane for integrate_lanes: per group of kLanes particles, round r
    // holds entry r of each, zero-slot padding beyond a particle's own.
    const std::size_t groups = n / kLanes;
    const auto entry_count = [&](std::size_t i) {
      return (row[i + 1] - row[i]) + (column_begin[i + 1] - column_begin[i]);
    };
    lane_incidence_begin_.resize(groups + 1);
    lane_incidence_begin_[0] = 0;
    for (std::size_t g = 0; g < groups; ++g) {
      std::uint32_t rounds = 0;
      for (std::size_t k = 0; k < kLanes; ++k) rounds = std::max(rounds, entry_count(g * kLanes + k));
      lane_incidence_begin_[g + 1] = lane_incidence_begin_[g] + rounds * kLanes;
    }
    lane_incidence_.resize(lane_incidence_begin_[groups]);
    constexpr std::size_t kGroupGrain = kRangeGrain / kLanes;  // groups of kLanes particles
    team_->for_ranges(groups, kGroupGrain, [&](std::size_t begin, std::size_t end) {
      for (std::size_t g = begin; g < end; ++g) {
        std::uint32_t* out = lane_incidence_.data() + lane_incidence_begin_[g];
        const std::uint32_t rounds = (lane_incidence_begin_[g + 1] - lane_incidence_begin_[g]) / kLanes;
        for (std::size_t k = 0; k < kLanes; ++k) {
          const std::size_t i = g * kLanes + k;
          std::uint32_t r = 0;
          for (std::uint32_t p = row[i]; p < row[i + 1]; ++p) out[kLanes * r++ + k] = row_entry(p);
          for (std::uint32_t q = column_begin[i]; q < column_begin[i + 1]; ++q)
            out[kLanes * r++ + k] = column_entry(column[q]);
          for (; r < rounds; ++r) out[kLanes * r + k] = zero_entry;
        }
      }
    });
    for_ranges(n, [&](std::size_t begin, std::size_t end) {
      for (std::size_t i = begin; i < end; ++i) {
        std::uint32_t* out = incidence_.data() + incidence_begin_[i];
        for (std::uint32_t p = row[i]; p < row[i + 1]; ++p) *out++ = row_entry(p);
        for (std::uint32_t k = column_begin[i]; k < column_begin[i + 1]; ++k) *out++ = column_entry(column[k]);
        std::fill(out, incidence_.data() + incidence_begin_[i + 1], zero_entry);
      }
    });
  }

  /// Runs the pair blocks (kBlockBatches batches each: a split of the pairs that does not depend
  /// on the thread count) chunk by chunk on the team, then adds the blocks' sums in
  /// block order: the sums have the same bits on any thread count.
  template <class Body>
  void parallel_blocks(std::size_t batches, Body&& body) {
    const std::size_t blocks = block_count(batches);
    block_sums_.resize(blocks);  // each block's body sets all its sums
    const double* positions = reinterpret_cast<const double*>(position_.data());
    const double* velocities = reinterpret_cast<const double*>(velocity_.data());
    const double* pair_forces = reinterpret_cast<const double*>(pair_force_.data());
    for_each_chunk([&](std::size_t c) {
      const WorkChunk& chunk = chunks_[c];
      Transfers::Cursor asked;
      const auto ask_before = [&](std::size_t unit) {
        chunk.pair_phase.ask_before(
            unit, asked,
            [&](std::uint32_t i) {
              __builtin_prefetch(positions + kDoublesPerRecord * i, 0, 3);
              __builtin_prefetch(velocities + kDoublesPerRecord * i, 0, 3);
            },
            [&](std::uint32_t line) { __builtin_prefetch(pair_forces + kDoublesPerLine * line, 1, 3); });
      };
      for (std::size_t b = chunk.block_begin; b < chunk.block_end; ++b) {
        ask_before(b - chunk.block_begin);
        body(b * kBlockBatches, std::min(batches, (b + 1) * kBlockBatches), block_sums_[b]);
        export_forces(chunk, b - chunk.block_begin);
      }
    });
    const double volume = cell_.volume();
    for (int d = 0; d < 3; ++d) {
      double stress = 0.0, stiffness = 0.0;
      for (const BlockSums& sums : block_sums_) {
        stress += sums.stress[d];
        stiffness += sums.stiffness[d];
      }
      contact_stress_[d] = stress / volume;
      affine_stiffness_[d] = stiffness / volume;
    }
    if constexpr (kCanBreak) {
      std::int64_t breaks = 0;
      for (const BlockSums& sums : block_sums_) breaks += sums.breaks;
      if (breaks > 0) collect_breaks();
    }
  }

  /// Copies the forces (and torques) of a chunk's block `unit` that other chunks gather to their
  /// export slots.
  void export_forces(const WorkChunk& chunk, std::size_t unit) {
    for (std::uint32_t k = chunk.export_begin[unit]; k < chunk.export_begin[unit + 1]; ++k) {
      const ForceExport& e = chunk.exports[k];
      pair_force_[e.slot] = pair_force_[e.pair];
      if constexpr (kRotates) {
        pair_torque_[2 * e.slot] = pair_torque_[2 * e.pair];
        pair_torque_[2 * e.slot + 1] = pair_torque_[2 * e.pair + 1];
      }
    }
  }

  /// Records the bonds that broke in this step's pair loop, in pair order, and clears the flags.
  void collect_breaks() {
    for (std::size_t i = 0; i < size(); ++i) {
      for (std::uint32_t p = list().row_begin(i); p < list().row_begin(i + 1); ++p) {
        History& h = history_[p];
        if (!Law::just_broke(h)) continue;
        BondBreak event = law_.broken_bond(h, pair_effective_radius_[p]);
        event.step = step_count_ + 1;
        event.time = static_cast<double>(event.step) * config_.time_step;
        event.particle_i = original_index_[i];
        event.particle_j = original_index_[list().second(p)];
        breaks_.push_back(event);
        ++broken_bonds_;
        Law::clear_break(h);
      }
    }
  }

  Law law_;
  SimulationConfig config_;
  BlowUpBounds blow_up_;
  PeriodicCell cell_;
  std::unique_ptr<ThreadTeam> team_;  ///< the scene's threads: config_.threads members
  double max_radius_ = 0.0;
  double min_radius_ = 0.0;

  // hot particle state (indexed in spatial order)
  std::vector<PositionRadius> position_;
  std::vector<VelocityMass> velocity_;
  std::vector<Vec3> force_;
  std::vector<double> inverse_mass_;
  std::vector<SpinInertia> spin_;  ///< Rotation::free only (empty otherwise)
  // cold particle state
  std::vector<std::uint32_t> original_index_;
  std::vector<std::array<std::int32_t, 3>> image_;  ///< edges crossed up to the last rebuild (image())

  // pairs
  NeighbourUpkeep upkeep_;  ///< the list, its reference and its rebuilds
  std::vector<History> history_;
  std::vector<History> spare_history_;          ///< rebuild buffer, kept to reuse its memory
  std::vector<Vec3> pair_force_;                ///< one per pair, then a zero slot and a padding slot
  std::vector<Vec3> pair_torque_;               ///< Rotation::free: two per pair (on first, on second), then zeros
  std::vector<std::uint32_t> incidence_begin_;  ///< per particle + 1: its range of incidence_
  std::vector<std::uint32_t> incidence_;        ///< the gather's entries (build_incidence)
  std::vector<std::uint32_t>
      lane_incidence_begin_;                   ///< per group of kLanes particles + 1: its range of lane_incidence_
  std::vector<std::uint32_t> lane_incidence_;  ///< the same entries lane by lane (build_incidence)
  std::vector<std::uint32_t> export_slot_;     ///< per pair: its export slot (plan_chunks) or kNoExport
  std::vector<std::uint32_t> pair_first_;
  std::vector<std::uint32_t> pair_second_;
  std::vector<double> pair_shift_[3];
  std::vector<double> pair_effective_radius_;
  std::vector<double> pair_effective_mass_;
  std::vector<double> pair_sum_radii_;

  std::vector<double> displacement_chunk_max_;
  Vec3 last_deformation_rate_;
  std::int64_t step_count_ = 0;
  double time_origin_ = 0.0;           ///< s: time() at time_origin_step_
  std::int64_t time_origin_step_ = 0;  ///< the step from which Δt has been config_.time_step

  // bond accounting (laws that can break)
  std::vector<BondBreak> breaks_;
  std::int64_t broken_bonds_ = 0;

  std::vector<WorkChunk> chunks_;

  // per-step sums for the servo
  std::vector<BlockSums> block_sums_;
  Vec3 contact_stress_;
  Vec3 affine_stiffness_;
};

}  // namespace triax
