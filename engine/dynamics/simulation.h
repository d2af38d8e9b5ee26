#pragma once
// The DEM loop for one periodic scene and one contact law: neighbour list upkeep, the pair force
// loop (periodic images, affine relative velocity, action–reaction), and leapfrog (velocity-Verlet
// equivalent) integration of the fluctuating velocities. Rotations are locked: no angular state.
//
// Determinism: the pair loop writes only per-pair slots; each particle then gathers its pair
// forces in a fixed order. No floating-point sum depends on how TBB splits the work, so the bits
// are the same on any thread count.
#include <algorithm>
#include <cstddef>
#if defined(__AVX512F__)
#include <immintrin.h>
#endif
#include <cmath>
#include <cstdint>
#include <functional>
#include <utility>
#include <stdexcept>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>
#include <tbb/task_arena.h>

#include "engine/cell/periodic_cell.h"
#include "engine/contact/contact_kinematics.h"
#include "engine/core/lanes.h"
#include "engine/core/vec3.h"
#include "engine/material/material.h"
#include "engine/neighbour/verlet_list.h"
#include "engine/particles/packing.h"

namespace triax {

/// Bounds past which a state is a numerical blow-up rather than physics (docs/stability.md, with
/// the values stable runs reach: far below both).
struct BlowUpBounds {
  /// Largest α/(Ri+Rj) of an interacting pair. Hertz and JKR are small-strain contact mechanics
  /// (a ≪ R); at 0.1 two equal spheres overlap by a fifth of their radius, a ≈ 0.63 R*.
  double overlap_ratio = 0.1;
  /// Largest step of a particle's fluctuating motion, in units of the smallest radius R_min: a
  /// contact is resolved over many steps only while a sphere moves a small fraction of a radius
  /// per step. Checked at no cost on the displacement the neighbour list already tracks: since
  /// every particle is within skin/2 of its position at the last rebuild before a step, a
  /// displacement beyond skin/2 + ratio·R_min after it means a step longer than ratio·R_min; a
  /// step longer than ratio·R_min + skin is always caught.
  double step_displacement_ratio = 0.1;

  /// No checks beyond non-finite states (e.g. geometric tests with arbitrary overlaps).
  static BlowUpBounds off();
};

/// The candidate skin the runner and `triax bench` use, over the list's skin: the bins are
/// searched at about every third rebuild instead of every one (docs/performance.md).
inline constexpr double kCandidateSkinRatio = 4.0;

struct SimulationConfig {
  double time_step = 0.0;   ///< Δt, s
  double skin = 0.0;        ///< Verlet skin added to the interaction range, m
  int threads = 1;          ///< TBB worker threads for this scene (≥ 1)
  bool spatial_sort = true; ///< reorder particles by cell-list bin at start (cache locality)
  /// Skin of the candidate list the neighbour list is rebuilt from, m; the bins are searched
  /// only when the candidates no longer cover every pair (docs/performance.md). A value ≤ skin
  /// searches the bins at every rebuild. The results do not depend on it.
  double candidate_skin = 0.0;
};

inline BlowUpBounds BlowUpBounds::off() {
  BlowUpBounds bounds;
  bounds.overlap_ratio = HUGE_VAL;
  bounds.step_displacement_ratio = HUGE_VAL;
  return bounds;
}

/// A bond that broke, as the loop records it (docs/model.md#cement-bond accounting).
struct BondBreakEvent {
  std::int64_t step = 0;        ///< step at which it broke
  std::uint32_t particle_i = 0; ///< particle indices in the original (packing) order
  std::uint32_t particle_j = 0;
  double normal_force = 0.0;    ///< elastic Fn at the break, N (negative: tension)
  double tangential_force = 0.0;  ///< |Ft| at the break, N
  double overlap = 0.0;         ///< α at the break, m (negative)
};

/// Thrown when a step leaves the bounds of a sane state (a blow-up): a non-finite position or
/// velocity, an overlap beyond BlowUpBounds::overlap_ratio, or a step displacement beyond
/// BlowUpBounds::step_displacement_ratio. The message names the step, the quantity, the
/// particles (packing order), the value and the bound.
class NumericalBlowUp : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Everything a scene needs to continue with identical bits: saved in checkpoints, and the
/// bridge between laws at the bonding event. Particles in the simulation's (spatial) order.
template <class History>
struct SimulationState {
  Vec3 cell_edges;              ///< m
  Vec3 true_strain_rates;       ///< 1/s, compression positive
  Vec3 last_deformation_rate;   ///< D of the last step, 1/s
  Vec3 reference_edges;         ///< cell edges at the last neighbour rebuild, m
  std::int64_t step_count = 0;
  std::int64_t rebuild_count = 0;
  std::int64_t broken_bonds = 0;
  double list_range = 0.0;      ///< 2 R_max + bond reach of the last rebuild, m
  std::vector<Vec3> scaled_position;     ///< cell units (not wrapped since the last rebuild)
  std::vector<double> radius;            ///< m
  std::vector<double> mass;              ///< kg
  std::vector<Vec3> velocity;            ///< fluctuating, m/s
  std::vector<Vec3> force;               ///< net force of the last step, N
  std::vector<std::uint32_t> original_index;
  std::vector<Vec3> reference_position;  ///< scaled positions at the last rebuild
  std::vector<std::uint32_t> row_begin;  ///< neighbour list rows
  std::vector<std::uint32_t> second;
  std::vector<ImageShift> shift;
  std::vector<History> history;          ///< per listed pair
};

template <class Law>
class Simulation {
  template <class>
  friend class Simulation;

 public:
  using History = typename Law::History;
  using State = SimulationState<History>;
  /// Laws whose pairs can hold a bond keep its α_break in the history (m, < 0 while bonded, else
  /// 0: a pair interacts while α > α_break) and report a break there (`just_broke`, `clear_break`).
  static constexpr bool kCanBreak = requires(typename Law::History h) {
    Law::clear_break(h);
    h.just_broke;
    h.break_overlap;
  };

  Simulation(const Packing& packing, const Material& material, Law law, SimulationConfig config)
      : law_(law), config_(config), cell_(packing.cell_edges),
        arena_(std::max(1, config.threads)) {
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
    rebuild();
  }

  /// Continues a saved state (a checkpoint): the run goes on with the same bits.
  Simulation(const State& state, Law law, SimulationConfig config)
      : law_(law), config_(config), cell_(state.cell_edges), arena_(std::max(1, config.threads)) {
    restore(state);
  }

  /// The state with every pair's history converted to another law's: `convert(old_history,
  /// overlap_m, effective_radius_m)` returns the new history (e.g. the bonding event, which
  /// bonds the touching pairs). The neighbour list is rebuilt for the new law's reach.
  template <class FromLaw, class Convert>
  Simulation(const Simulation<FromLaw>& from, Law law, Convert&& convert)
      : law_(law), config_(from.config_), blow_up_(from.blow_up_), cell_(from.cell_.edges()),
        arena_(std::max(1, from.config_.threads)) {
    const auto old = from.state();
    State state;
    state.cell_edges = old.cell_edges;
    state.true_strain_rates = old.true_strain_rates;
    state.last_deformation_rate = old.last_deformation_rate;
    state.reference_edges = old.reference_edges;
    state.step_count = old.step_count;
    state.rebuild_count = old.rebuild_count;
    state.list_range = old.list_range;
    state.scaled_position = old.scaled_position;
    state.radius = old.radius;
    state.mass = old.mass;
    state.velocity = old.velocity;
    state.force = old.force;
    state.original_index = old.original_index;
    state.reference_position = old.reference_position;
    state.row_begin = old.row_begin;
    state.second = old.second;
    state.shift = old.shift;
    state.history.resize(old.history.size());
    restore_geometry_only(state);
    for (std::size_t i = 0; i < size(); ++i) {
      for (std::uint32_t p = list_.row_begin(i); p < list_.row_begin(i + 1); ++p) {
        const std::uint32_t j = list_.second(p);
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
    s.reference_edges = reference_edges_;
    s.step_count = step_count_;
    s.rebuild_count = rebuild_count_;
    s.broken_bonds = broken_bonds_;
    s.list_range = list_range_;
    const std::size_t n = size();
    s.scaled_position.resize(n);
    s.radius.resize(n);
    s.mass.resize(n);
    s.velocity.resize(n);
    for (std::size_t i = 0; i < n; ++i) {
      s.scaled_position[i] = {position_[i].x, position_[i].y, position_[i].z};
      s.radius[i] = position_[i].radius;
      s.mass[i] = velocity_[i].mass;
      s.velocity[i] = velocity_[i].velocity;
    }
    s.force = force_;
    s.original_index = original_index_;
    s.reference_position = reference_position_;
    s.row_begin = list_.row_begins();
    s.second = list_.seconds();
    s.shift = list_.shifts();
    s.history = history_;
    return s;
  }

  // ---- driving ---------------------------------------------------------------------------------
  /// True strain rates of the cell, compression positive, 1/s.
  void set_true_strain_rates(const Vec3& rates) { cell_.set_true_strain_rates(rates); }
  void set_law(const Law& law) { law_ = law; }
  [[nodiscard]] const Law& law() const { return law_; }
  [[nodiscard]] double time_step() const { return config_.time_step; }
  /// Where a step throws NumericalBlowUp (defaults: BlowUpBounds{}).
  void set_blow_up_bounds(const BlowUpBounds& bounds) { blow_up_ = bounds; }
  [[nodiscard]] const BlowUpBounds& blow_up_bounds() const { return blow_up_; }

  /// Worker threads of this scene from now on (≥ 1). The results do not depend on it.
  void set_threads(int threads) {
    threads = std::max(1, threads);
    if (threads == config_.threads) return;
    config_.threads = threads;
    arena_.terminate();
    arena_.initialize(threads);
    plan_chunks();
  }
  [[nodiscard]] int threads() const { return config_.threads; }

  void run(std::int64_t steps) {
    arena_.execute([&] {
      for (std::int64_t s = 0; s < steps; ++s) advance_one_step();
    });
  }
  void step() { run(1); }

  // ---- state -------------------------------------------------------------------------------
  [[nodiscard]] std::size_t size() const { return position_.size(); }
  [[nodiscard]] const PeriodicCell& cell() const { return cell_; }
  [[nodiscard]] std::int64_t step_count() const { return step_count_; }
  [[nodiscard]] double time() const { return static_cast<double>(step_count_) * config_.time_step; }
  [[nodiscard]] std::int64_t rebuild_count() const { return rebuild_count_; }
  /// Searches of the bins for the candidate list since construction (not checkpointed).
  [[nodiscard]] std::int64_t candidate_build_count() const { return candidate_build_count_; }
  /// Real position in [0, L), m
  [[nodiscard]] Vec3 position(std::size_t i) const { return hadamard(wrap(scaled(i)), cell_.edges()); }
  [[nodiscard]] Vec3 scaled(std::size_t i) const { return {position_[i].x, position_[i].y, position_[i].z}; }
  [[nodiscard]] double radius(std::size_t i) const { return position_[i].radius; }
  /// Fluctuating velocity (affine field removed) at the last half step, m/s
  [[nodiscard]] Vec3 velocity(std::size_t i) const { return velocity_[i].velocity; }
  [[nodiscard]] double mass(std::size_t i) const { return velocity_[i].mass; }
  /// Net force (elastic + damping) of the last step, N
  [[nodiscard]] const Vec3& force(std::size_t i) const { return force_[i]; }
  /// Index of particle i in the packing it was built from.
  [[nodiscard]] std::uint32_t original_index(std::size_t i) const { return original_index_[i]; }
  [[nodiscard]] const VerletList& neighbours() const { return list_; }
  [[nodiscard]] const std::vector<History>& histories() const { return history_; }
  [[nodiscard]] std::vector<History>& histories() { return history_; }
  /// Breaks recorded since the last call (moved out), for laws whose bonds break.
  std::vector<BondBreakEvent> take_breaks() { return std::exchange(breaks_, {}); }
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
    const std::uint32_t j = list_.second(p);
    const ImageShift& s = list_.shift(p);
    const Vec3 d{position_[j].x - position_[i].x + s.x, position_[j].y - position_[i].y + s.y,
                 position_[j].z - position_[i].z + s.z};
    return hadamard(d, cell_.edges());
  }

  /// Calls visit(i, j, pair_index, branch, overlap, history) for every listed pair.
  template <class Visit>
  void for_each_pair(Visit&& visit) const {
    for (std::size_t i = 0; i < size(); ++i) {
      for (std::uint32_t p = list_.row_begin(i); p < list_.row_begin(i + 1); ++p) {
        const Vec3 l = branch(i, p);
        const std::uint32_t j = list_.second(p);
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
    for (std::size_t k = 0; k < n; ++k) {
      const std::uint32_t i = original_index_[k];
      out.positions[i] = position(k);
      out.radii[i] = radius(k);
      out.velocities[i] = velocity(k);
    }
    return out;
  }

  /// Rebuilds the neighbour list now, keeping every listed pair's history.
  void rebuild() {
    arena_.execute([&] { rebuild_list(); });
  }

 private:
  /// Particles, cell and list from a state, histories left as they are.
  void restore_geometry_only(const State& s) {
    const std::size_t n = s.radius.size();
    if (s.scaled_position.size() != n || s.mass.size() != n || s.velocity.size() != n ||
        s.original_index.size() != n || s.reference_position.size() != n || s.row_begin.size() != n + 1)
      throw std::invalid_argument("simulation state: particle arrays differ in length");
    cell_ = PeriodicCell(s.cell_edges);
    cell_.set_true_strain_rates(s.true_strain_rates);
    last_deformation_rate_ = s.last_deformation_rate;
    reference_edges_ = s.reference_edges;
    step_count_ = s.step_count;
    rebuild_count_ = s.rebuild_count;
    broken_bonds_ = s.broken_bonds;
    list_range_ = s.list_range;
    position_.resize(n);
    velocity_.resize(n);
    inverse_mass_.resize(n);
    max_radius_ = 0.0;
    min_radius_ = HUGE_VAL;
    for (std::size_t i = 0; i < n; ++i) {
      if (!std::isfinite(norm2(s.scaled_position[i])) || !std::isfinite(norm2(s.velocity[i])))
        throw std::invalid_argument(fmt::format("simulation state: particle {} has a non-finite position or velocity",
                                                s.original_index[i]));
      position_[i] = {s.scaled_position[i].x, s.scaled_position[i].y, s.scaled_position[i].z, s.radius[i]};
      velocity_[i] = {s.velocity[i], s.mass[i]};
      inverse_mass_[i] = 1.0 / s.mass[i];
      max_radius_ = std::max(max_radius_, s.radius[i]);
      min_radius_ = std::min(min_radius_, s.radius[i]);
    }
    force_ = s.force.size() == n ? s.force : std::vector<Vec3>(n, Vec3{});
    original_index_ = s.original_index;
    reference_position_ = s.reference_position;
    list_.assign(s.row_begin, s.second, s.shift);
    candidate_reference_.clear();  // candidates of the state replaced: the next rebuild searches the bins
    cell_.require_thickness(interaction_range());
  }

  void restore(const State& s) {
    restore_geometry_only(s);
    if (s.history.size() != list_.pair_count())
      throw std::invalid_argument("simulation state: histories differ from the neighbour list in length");
    history_ = s.history;
    prepare_pairs();
    max_displacement2_ = 0.0;
  }

  // 32-byte aligned: a record never straddles two cache lines.
  struct alignas(32) PositionRadius {
    double x, y, z;   ///< scaled position, cell units
    double radius;    ///< m
  };
  struct alignas(32) VelocityMass {
    Vec3 velocity;    ///< fluctuating velocity, m/s
    double mass;      ///< kg
  };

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

  void advance_one_step() {
    compute_pair_forces_on_lanes();
    integrate();
    ++step_count_;
    if (needs_rebuild()) rebuild_list();
  }

  /// Every law runs on SIMD lanes through `force_kernel<LaneReal>` (docs/model.md#contact-mechanics laws as value types).
  static constexpr bool kHasLaneKernel = requires(const Law& law, LaneReal r, Vec3Of<LaneReal> v) {
    law.template force_kernel<LaneReal>(r, v, v, r, r, v, r, 1.0);
  } || requires(const Law& law, LaneReal r, Vec3Of<LaneReal> v) {
    law.template force_kernel<LaneReal>(r, v, v, r, r, r, v, r, 1.0);
  };
  static_assert(kHasLaneKernel, "a contact law needs force_kernel<Real> over SIMD lanes");

  /// Sums over the contacts of one block of rows, for the servo: diagonal of Σ f ⊗ l (N·m) and of
  /// Σ kn (n ⊗ l)² (N·m, the affine stiffness times V).
  struct BlockSums {
    double stress[3] = {0.0, 0.0, 0.0};
    double stiffness[3] = {0.0, 0.0, 0.0};
    std::int64_t breaks = 0;
    bool beyond_overlap_bound = false;  ///< a pair's α/(Ri+Rj) is beyond the bound or not finite
  };

  /// Lanes over consecutive pairs of the list, kLanes at a time, branch-free: pairs that do not
  /// touch are computed and masked out. Every pair goes through the same instructions, so the
  /// result does not depend on how the pairs are split between threads.
  void compute_pair_forces_on_lanes() {
    const LaneInputs in{position_.data(),
                        velocity_.data(),
                        pair_first_.data(),
                        pair_second_.data(),
                        {pair_shift_[0].data(), pair_shift_[1].data(), pair_shift_[2].data()},
                        pair_effective_radius_.data(),
                        pair_effective_mass_.data(),
                        pair_sum_radii_.data(),
                        history_.data(),
                        pair_force_.data(),
                        cell_.edges(),
                        last_deformation_rate_,
                        config_.time_step,
                        blow_up_.overlap_ratio};
    const Law law = law_;
    const std::size_t pairs = list_.pair_count();
    const std::size_t batches = (pairs + kLanes - 1) / kLanes;
    parallel_blocks(batches, [&](std::size_t begin, std::size_t end, BlockSums& sums) {
      LaneSums lanes;
      for (std::size_t b = begin; b < end; ++b)
        evaluate_lanes(b * kLanes, static_cast<int>(std::min<std::size_t>(kLanes, pairs - b * kLanes)), law, in, lanes);
      for (int d = 0; d < 3; ++d) {
        sums.stress[d] = stdx::reduce(lanes.stress[d]);
        sums.stiffness[d] = stdx::reduce(lanes.stiffness[d]);
      }
      sums.breaks = lanes.breaks;
      sums.beyond_overlap_bound = stdx::any_of(lanes.beyond_overlap_bound);
    });
    for (const BlockSums& sums : block_sums_)
      if (sums.beyond_overlap_bound) throw_overlap_blow_up();
  }

  struct LaneInputs {
    const PositionRadius* pos;
    const VelocityMass* vel;
    const std::uint32_t* first;   ///< padded to a multiple of kLanes
    const std::uint32_t* second;  ///< padded
    const double* shift[3];       ///< image shift per axis, padded
    const double* effective_radius;  ///< padded
    const double* effective_mass;    ///< padded
    const double* sum_radii;         ///< Ri + Rj, padded
    History* history;
    Vec3* pair_force;
    Vec3 edges;
    Vec3 rate;
    double dt;
    double overlap_ratio_bound;  ///< BlowUpBounds::overlap_ratio
  };

  /// Field `offset` (in doubles) of the 32-byte records `base[index[k]]`, k < kLanes.
  [[gnu::always_inline]] static LaneReal gather_records(const double* base, const std::uint32_t* index, int offset) {
#if defined(__AVX512F__)
    if constexpr (kLanes == 8) {
      const __m256i records = _mm256_slli_epi32(_mm256_loadu_si256(reinterpret_cast<const __m256i*>(index)), 2);
      return LaneReal(_mm512_i32gather_pd(records, base + offset, 8));
    }
#endif
    return LaneReal([&](auto k) { return base[4 * static_cast<std::size_t>(index[k]) + offset]; });
  }
  /// Field `offset` of History records p0 + k (k clamped to count − 1).
  [[gnu::always_inline]] static LaneReal gather_history(const History* history, std::size_t p0, int count, int offset) {
    constexpr int kStride = static_cast<int>(sizeof(History) / sizeof(double));
    const double* base = reinterpret_cast<const double*>(history + p0);
#if defined(__AVX512F__)
    if constexpr (kLanes == 8) {
      const __m256i lane = _mm256_min_epi32(_mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7), _mm256_set1_epi32(count - 1));
      return LaneReal(_mm512_i32gather_pd(_mm256_mullo_epi32(lane, _mm256_set1_epi32(kStride)), base + offset, 8));
    }
#endif
    return LaneReal([&](auto k) { return base[kStride * std::min(static_cast<int>(k), count - 1) + offset]; });
  }

  /// The histories of pairs p0 + k as lanes. A full batch of 32-byte records is read with four
  /// contiguous loads and a transpose (AVX-512), a partial one lane by lane.
  [[gnu::always_inline]] static void load_history(const History* history, std::size_t p0, int count,
                                                  Vec3Of<LaneReal>& tangential, LaneReal& stiffness) {
#if defined(__AVX512F__)
    if constexpr (kLanes == 8 && sizeof(History) == 4 * sizeof(double)) {
      if (count == kLanes) {
        const double* base = reinterpret_cast<const double*>(history + p0);
        const __m512d r0 = _mm512_loadu_pd(base), r1 = _mm512_loadu_pd(base + 8);
        const __m512d r2 = _mm512_loadu_pd(base + 16), r3 = _mm512_loadu_pd(base + 24);
        const __m512i xy = _mm512_setr_epi64(0, 4, 8, 12, 1, 5, 9, 13);
        const __m512i zk = _mm512_setr_epi64(2, 6, 10, 14, 3, 7, 11, 15);
        const __m512d xy01 = _mm512_permutex2var_pd(r0, xy, r1), xy23 = _mm512_permutex2var_pd(r2, xy, r3);
        const __m512d zk01 = _mm512_permutex2var_pd(r0, zk, r1), zk23 = _mm512_permutex2var_pd(r2, zk, r3);
        tangential.x = LaneReal(_mm512_shuffle_f64x2(xy01, xy23, _MM_SHUFFLE(1, 0, 1, 0)));
        tangential.y = LaneReal(_mm512_shuffle_f64x2(xy01, xy23, _MM_SHUFFLE(3, 2, 3, 2)));
        tangential.z = LaneReal(_mm512_shuffle_f64x2(zk01, zk23, _MM_SHUFFLE(1, 0, 1, 0)));
        stiffness = LaneReal(_mm512_shuffle_f64x2(zk01, zk23, _MM_SHUFFLE(3, 2, 3, 2)));
        return;
      }
    }
#endif
    tangential = {gather_history(history, p0, count, 0), gather_history(history, p0, count, 1),
                  gather_history(history, p0, count, 2)};
    stiffness = gather_history(history, p0, count, 3);
  }

  /// Writes a full batch of histories back with the inverse transpose; false when the batch is
  /// partial or the target has no AVX-512 (the caller stores lane by lane).
  [[gnu::always_inline]] static bool store_history([[maybe_unused]] History* history, [[maybe_unused]] std::size_t p0,
                                                   [[maybe_unused]] int count, [[maybe_unused]] const LaneReal& x,
                                                   [[maybe_unused]] const LaneReal& y, [[maybe_unused]] const LaneReal& z,
                                                   [[maybe_unused]] const LaneReal& k) {
#if defined(__AVX512F__)
    if constexpr (kLanes == 8 && sizeof(History) == 4 * sizeof(double)) {
      if (count == kLanes) {
        const __m512d vx = static_cast<__m512d>(x), vy = static_cast<__m512d>(y);
        const __m512d vz = static_cast<__m512d>(z), vk = static_cast<__m512d>(k);
        // Inverse of load_history: [x0 y0 z0 k0 x1 y1 z1 k1] per pair of records.
        const __m512d xy_low = _mm512_shuffle_f64x2(vx, vy, _MM_SHUFFLE(1, 0, 1, 0));   // x0..3 y0..3
        const __m512d xy_high = _mm512_shuffle_f64x2(vx, vy, _MM_SHUFFLE(3, 2, 3, 2));  // x4..7 y4..7
        const __m512d zk_low = _mm512_shuffle_f64x2(vz, vk, _MM_SHUFFLE(1, 0, 1, 0));
        const __m512d zk_high = _mm512_shuffle_f64x2(vz, vk, _MM_SHUFFLE(3, 2, 3, 2));
        const __m512i first = _mm512_setr_epi64(0, 4, 8, 12, 1, 5, 9, 13);
        const __m512i second = _mm512_setr_epi64(2, 6, 10, 14, 3, 7, 11, 15);
        double* base = reinterpret_cast<double*>(history + p0);
        _mm512_storeu_pd(base, _mm512_permutex2var_pd(xy_low, first, zk_low));
        _mm512_storeu_pd(base + 8, _mm512_permutex2var_pd(xy_low, second, zk_low));
        _mm512_storeu_pd(base + 16, _mm512_permutex2var_pd(xy_high, first, zk_high));
        _mm512_storeu_pd(base + 24, _mm512_permutex2var_pd(xy_high, second, zk_high));
        return true;
      }
    }
#endif
    return false;
  }

  /// Writes a full batch of pair forces (8 × Vec3, 24 contiguous doubles) from lanes; false when
  /// the batch is partial or the target has no AVX-512.
  [[gnu::always_inline]] static bool store_forces([[maybe_unused]] Vec3* pair_force, [[maybe_unused]] std::size_t p0,
                                                  [[maybe_unused]] int count, [[maybe_unused]] const LaneReal& x,
                                                  [[maybe_unused]] const LaneReal& y, [[maybe_unused]] const LaneReal& z) {
#if defined(__AVX512F__)
    if constexpr (kLanes == 8 && sizeof(Vec3) == 3 * sizeof(double)) {
      if (count == kLanes) {
        const __m512d vx = static_cast<__m512d>(x), vy = static_cast<__m512d>(y), vz = static_cast<__m512d>(z);
        // [x0 y0 z0 x1 y1 z1 x2 y2] [z2 x3 y3 z3 x4 y4 z4 x5] [y5 z5 x6 y6 z6 x7 y7 z7]
        const __m512d xy0 = _mm512_permutex2var_pd(vx, _mm512_setr_epi64(0, 8, 0, 1, 9, 0, 2, 10), vy);
        const __m512d xy1 = _mm512_permutex2var_pd(vx, _mm512_setr_epi64(0, 3, 11, 0, 4, 12, 0, 5), vy);
        const __m512d xy2 = _mm512_permutex2var_pd(vx, _mm512_setr_epi64(13, 0, 6, 14, 0, 7, 15, 0), vy);
        double* base = reinterpret_cast<double*>(pair_force + p0);
        _mm512_storeu_pd(base, _mm512_permutex2var_pd(xy0, _mm512_setr_epi64(0, 1, 8, 3, 4, 9, 6, 7), vz));
        _mm512_storeu_pd(base + 8, _mm512_permutex2var_pd(xy1, _mm512_setr_epi64(10, 1, 2, 11, 4, 5, 12, 7), vz));
        _mm512_storeu_pd(base + 16, _mm512_permutex2var_pd(xy2, _mm512_setr_epi64(0, 13, 2, 3, 14, 5, 6, 15), vz));
        return true;
      }
    }
#endif
    return false;
  }

  /// One SIMD batch of consecutive pairs [p0, p0 + count). Flattened: the SIMD library's small
  /// functions must all be inlined to stay in registers.
  /// Per-lane running sums of a block (reduced across lanes once, at the block's end).
  struct LaneSums {
    LaneReal stress[3] = {LaneReal(0.0), LaneReal(0.0), LaneReal(0.0)};
    LaneReal stiffness[3] = {LaneReal(0.0), LaneReal(0.0), LaneReal(0.0)};
    std::int64_t breaks = 0;  ///< bonds broken in the block
    LaneMask beyond_overlap_bound = LaneMask(false);  ///< α > bound·(Ri+Rj), or α not finite
  };

  [[gnu::flatten]] static void evaluate_lanes(std::size_t p0, int count, const Law& law, const LaneInputs& in,
                                              LaneSums& sums) {
    static_assert(sizeof(PositionRadius) == 4 * sizeof(double) && sizeof(VelocityMass) == 4 * sizeof(double));
    static_assert(sizeof(History) % sizeof(double) == 0 && offsetof(History, tangential_stiffness) == 3 * sizeof(double));
    const double* pos = reinterpret_cast<const double*>(in.pos);
    const double* vel = reinterpret_cast<const double*>(in.vel);
    const std::uint32_t* first = in.first + p0;
    const std::uint32_t* second = in.second + p0;
    const auto contiguous = [&](const double* v) { return LaneReal(v + p0, stdx::element_aligned); };
    const Vec3Of<LaneReal> branch{
        (gather_records(pos, second, 0) - gather_records(pos, first, 0) + contiguous(in.shift[0])) * LaneReal(in.edges.x),
        (gather_records(pos, second, 1) - gather_records(pos, first, 1) + contiguous(in.shift[1])) * LaneReal(in.edges.y),
        (gather_records(pos, second, 2) - gather_records(pos, first, 2) + contiguous(in.shift[2])) * LaneReal(in.edges.z)};
    const LaneReal sum_radii = contiguous(in.sum_radii);
    const LaneReal distance = square_root(dot(branch, branch));
    const LaneReal overlap = sum_radii - distance;
    // Blow-up watch: written !(α ≤ bound) so that a NaN overlap is caught too. Padding lanes copy
    // the last pair, so they never flag a pair that does not.
    sums.beyond_overlap_bound = sums.beyond_overlap_bound || !(overlap <= LaneReal(in.overlap_ratio_bound) * sum_radii);
    const Vec3Of<LaneReal> normal = branch * (LaneReal(1.0) / distance);
    const Vec3Of<LaneReal> velocity{
        gather_records(vel, second, 0) - gather_records(vel, first, 0) + LaneReal(in.rate.x) * branch.x,
        gather_records(vel, second, 1) - gather_records(vel, first, 1) + LaneReal(in.rate.y) * branch.y,
        gather_records(vel, second, 2) - gather_records(vel, first, 2) + LaneReal(in.rate.z) * branch.z};
    Vec3Of<LaneReal> tangential;
    LaneReal stiffness;
    load_history(in.history, p0, count, tangential, stiffness);
    const LaneMask valid = LaneReal([&](auto k) { return double(int(k) < count); }) > LaneReal(0.0);
    LaneReal break_overlap(0.0);
    LaneMask broke(false);
    const Vec3Of<LaneReal> loaded_tangential = tangential;
    const LaneReal loaded_stiffness = stiffness;
    ContactForce<LaneReal> result;
    if constexpr (kCanBreak) {
      static_assert(offsetof(History, break_overlap) == 4 * sizeof(double));
      break_overlap = gather_history(in.history, p0, count, 4);
      broke = valid && break_overlap < LaneReal(0.0) && !(overlap > break_overlap);
      result = law.template force_kernel<LaneReal>(overlap, normal, velocity, contiguous(in.effective_radius),
                                                   contiguous(in.effective_mass), break_overlap, tangential,
                                                   stiffness, in.dt);
    } else {
      result = law.template force_kernel<LaneReal>(overlap, normal, velocity, contiguous(in.effective_radius),
                                                   contiguous(in.effective_mass), tangential, stiffness, in.dt);
    }
    const LaneMask touching = valid && overlap > break_overlap;
    const LaneReal zero(0.0);
    const Vec3Of<LaneReal> elastic_on_j = normal * result.normal_force - tangential;  // −(elastic force on i)
    const LaneReal axial[3] = {normal.x * branch.x, normal.y * branch.y, normal.z * branch.z};
    sums.stress[0] += select(touching, elastic_on_j.x * branch.x, zero);
    sums.stress[1] += select(touching, elastic_on_j.y * branch.y, zero);
    sums.stress[2] += select(touching, elastic_on_j.z * branch.z, zero);
    for (int d = 0; d < 3; ++d) sums.stiffness[d] += select(touching, result.normal_stiffness * axial[d] * axial[d], zero);
    const LaneReal tx = select(touching, tangential.x, zero), ty = select(touching, tangential.y, zero);
    const LaneReal tz = select(touching, tangential.z, zero), tk = select(touching, stiffness, zero);
    const LaneReal fx = select(touching, result.total.x, zero), fy = select(touching, result.total.y, zero);
    const LaneReal fz = select(touching, result.total.z, zero);
    if (store_history(in.history, p0, count, tx, ty, tz, tk) && store_forces(in.pair_force, p0, count, fx, fy, fz))
      return;
    alignas(64) double out[7][kLanes];
    tx.copy_to(out[0], stdx::vector_aligned);
    ty.copy_to(out[1], stdx::vector_aligned);
    tz.copy_to(out[2], stdx::vector_aligned);
    tk.copy_to(out[3], stdx::vector_aligned);
    fx.copy_to(out[4], stdx::vector_aligned);
    fy.copy_to(out[5], stdx::vector_aligned);
    fz.copy_to(out[6], stdx::vector_aligned);
    for (int k = 0; k < count; ++k) {
      in.history[p0 + k].tangential_force = {out[0][k], out[1][k], out[2][k]};
      in.history[p0 + k].tangential_stiffness = out[3][k];
      in.pair_force[p0 + k] = {out[4][k], out[5][k], out[6][k]};
    }
    if constexpr (kCanBreak) {
      if (any_lane(broke)) record_breaks(in.history, p0, broke, loaded_tangential, loaded_stiffness, sums);
    }
  }

  /// The bonds of the `broke` lanes were pulled past α_break this step (docs/model.md#cement-bond): each pair
  /// becomes broken and keeps its last bonded Ft and kt (as loaded, before this step) for
  /// collect_breaks; its force slot already holds zero (the lane did not interact).
  static void record_breaks(History* history, std::size_t p0, const LaneMask& broke,
                            const Vec3Of<LaneReal>& tangential, const LaneReal& stiffness, LaneSums& sums) {
    for (int k = 0; k < kLanes; ++k) {
      if (!broke[k]) continue;
      History& h = history[p0 + static_cast<std::size_t>(k)];
      h.tangential_force = {tangential.x[k], tangential.y[k], tangential.z[k]};
      h.tangential_stiffness = stiffness[k];
      Law::separate(h);
      ++sums.breaks;
    }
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
    auto* pos = position_.data();
    auto* vel = velocity_.data();
    Vec3* force = force_.data();
    const double* inverse_mass = inverse_mass_.data();
    const auto* reference = reference_position_.data();
    const Vec3 edges = cell_.edges();
    const double* pair_force_doubles = reinterpret_cast<const double*>(pair_force);
    displacement_chunk_max_.resize(chunks_.size());
    // Displacement bound for the rebuild check: max over particles of |L ⊙ (s − s_ref)|².
    tbb::parallel_for(
        tbb::blocked_range<std::size_t>(0, chunks_.size(), 1),
        [&](const tbb::blocked_range<std::size_t>& r) {
          for (std::size_t c = r.begin(); c != r.end(); ++c) {
            const WorkChunk& chunk = chunks_[c];
            typename Transfers::Cursor asked;
            const auto ask_before = [&](std::size_t unit) {
              chunk.integration.ask_before(
                  unit, asked, [&](std::uint32_t line) { __builtin_prefetch(pair_force_doubles + kDoublesPerLine * line, 0, 3); },
                  [&](std::uint32_t i) {
                    __builtin_prefetch(pos + i, 1, 3);
                    __builtin_prefetch(vel + i, 1, 3);
                  });
            };
            // Register copies: the stores below could alias the captured locals otherwise.
            const double step = dt;
            const Vec3 to_scaled = inverse_mid, cell = edges;
            double max2 = 0.0;
            for (std::size_t u = 0; u < chunk.spans(); ++u) {
              ask_before(u);
              const auto [begin, end] = chunk.span(u);
              for (std::size_t i = begin; i < end; ++i) {
                Vec3 f = force[i] = gather(i, incidence_begin, incidence, pair_force);
                VelocityMass& v = vel[i];
                v.velocity += f * (inverse_mass[i] * step);
                PositionRadius& x = pos[i];
                x.x += v.velocity.x * to_scaled.x;
                x.y += v.velocity.y * to_scaled.y;
                x.z += v.velocity.z * to_scaled.z;
                const Vec3 d{(x.x - reference[i].x) * cell.x, (x.y - reference[i].y) * cell.y,
                             (x.z - reference[i].z) * cell.z};
                max2 = std::max(max2, norm2(d));
              }
            }
            displacement_chunk_max_[c] = max2;
          }
        },
        tbb::static_partitioner());
    max_displacement2_ = *std::max_element(displacement_chunk_max_.begin(), displacement_chunk_max_.end());
    // Blow-up watch (BlowUpBounds::step_displacement_ratio). A NaN position is not seen by the
    // max: the next force evaluation's overlap check catches it.
    const double limit = 0.5 * config_.skin + blow_up_.step_displacement_ratio * min_radius_;
    if (!std::isfinite(max_displacement2_) || !(max_displacement2_ <= limit * limit)) throw_step_blow_up();
  }

  // ---- blow-up diagnostics (cold: only after a check of the loop has fired) ---------------------
  [[nodiscard]] std::string time_step_advice() const {
    return fmt::format("Δt = {:.4g} s is too long for the stiffness of this scene, or the scene is unphysical "
                       "(lower the time-step factor; docs/stability.md)",
                       config_.time_step);
  }

  /// The pair with the largest α/(Ri+Rj) (or a non-finite one) at this step's force evaluation.
  [[gnu::cold, gnu::noinline]] void throw_overlap_blow_up() const {
    double worst = -HUGE_VAL, worst_overlap = 0.0;
    std::size_t worst_i = 0, worst_j = 0;
    for (std::size_t i = 0; i < size(); ++i) {
      for (std::uint32_t p = list_.row_begin(i); p < list_.row_begin(i + 1); ++p) {
        const std::uint32_t j = list_.second(p);
        const double sum_radii = position_[i].radius + position_[j].radius;
        const double overlap = sum_radii - norm(branch(i, p));
        if (!std::isfinite(overlap))
          throw NumericalBlowUp(fmt::format("numerical blow-up at step {}: the overlap of particles {} and {} is {} "
                                            "(a position is no longer finite); {}",
                                            step_count_ + 1, original_index_[i], original_index_[j], overlap,
                                            time_step_advice()));
        if (overlap / sum_radii > worst) {
          worst = overlap / sum_radii;
          worst_overlap = overlap;
          worst_i = i;
          worst_j = j;
        }
      }
    }
    throw NumericalBlowUp(fmt::format(
        "numerical blow-up at step {}: overlap α/(Ri+Rj) = {:.4g} of particles {} and {} (α = {:.4g} m) is beyond "
        "the bound {:g}, where Hertz–JKR contact mechanics no longer holds; {}",
        step_count_ + 1, worst, original_index_[worst_i], original_index_[worst_j], worst_overlap,
        blow_up_.overlap_ratio, time_step_advice()));
  }

  /// The particle with the largest step |v′|Δt (or a non-finite state) after this step's kick.
  [[gnu::cold, gnu::noinline]] void throw_step_blow_up() const {
    const double dt = config_.time_step;
    double worst = -HUGE_VAL;
    std::size_t worst_i = 0;
    for (std::size_t i = 0; i < size(); ++i) {
      const Vec3& v = velocity_[i].velocity;
      const PositionRadius& x = position_[i];
      if (!std::isfinite(norm2(v)) || !std::isfinite(x.x + x.y + x.z))
        throw NumericalBlowUp(fmt::format("numerical blow-up at step {}: particle {} has a non-finite state "
                                          "(velocity ({}, {}, {}) m/s, net force ({}, {}, {}) N); {}",
                                          step_count_ + 1, original_index_[i], v.x, v.y, v.z, force_[i].x,
                                          force_[i].y, force_[i].z, time_step_advice()));
      if (norm(v) * dt > worst) {
        worst = norm(v) * dt;
        worst_i = i;
      }
    }
    const double radius = position_[worst_i].radius;
    throw NumericalBlowUp(fmt::format(
        "numerical blow-up at step {}: particle {} moved {:.4g} of its radius in one step (|v′|Δt = {:.4g} m, "
        "R = {:.4g} m), beyond the bound {:g}·R_min = {:.4g} m: the fluctuating motion has run away; {}",
        step_count_ + 1, original_index_[worst_i], worst / radius, worst, radius, blow_up_.step_displacement_ratio,
        blow_up_.step_displacement_ratio * min_radius_, time_step_advice()));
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

  /// How much closer two particles can have come since a list was built at cell edges `built`:
  /// 2 max|δ| (fluctuating motion) plus (1 − λmin)·`distance`, λ = L/L_built per axis, for a
  /// pair `distance` (m) apart then. `max_displacement2` is max |L ⊙ (s − s_built)|², m².
  [[nodiscard]] double largest_approach(double max_displacement2, const Vec3& built, double distance) const {
    const Vec3& edges = cell_.edges();
    double stretch_min = 1.0;
    for (int k = 0; k < 3; ++k) stretch_min = std::min(stretch_min, edges[k] / built[k]);
    return 2.0 * std::sqrt(max_displacement2) + (1.0 - stretch_min) * distance;
  }

  [[nodiscard]] bool needs_rebuild() const {
    // A pair outside the list at the last build was farther than Ri + Rj + reach + skin: the list
    // stays complete while it cannot have come closer by the skin.
    return largest_approach(max_displacement2_, reference_edges_, list_range_ + config_.skin) >= config_.skin;
  }

  void rebuild_list() {
    cell_.require_thickness(interaction_range());
    const std::size_t n = size();
    // Buffers kept from the last rebuild (no allocation, no fresh pages): the new reference
    // positions are written into the spare one, which then becomes the reference.
    std::vector<Vec3>& scaled_positions = spare_reference_;
    std::vector<double>& radii = list_radii_;
    scaled_positions.resize(n);
    radii.resize(n);
    for_ranges(n, [&](std::size_t begin, std::size_t end) {
      for (std::size_t i = begin; i < end; ++i) {
        const Vec3 s = wrap({position_[i].x, position_[i].y, position_[i].z});
        position_[i].x = s.x;
        position_[i].y = s.y;
        position_[i].z = s.z;
        scaled_positions[i] = s;
        radii[i] = position_[i].radius;
      }
    });
    double reach = 0.0;
    if constexpr (kCanBreak) {
      reach = max_over(history_.size(), [&](std::size_t begin, std::size_t end) {
        double r = 0.0;
        for (std::size_t p = begin; p < end; ++p) r = std::max(r, Law::reach(history_[p]));
        return r;
      });
    }
    list_range_ = 2.0 * max_radius_ + reach;
    // Build into the spare list (reusing its buffers), then swap: the old list becomes the spare.
    if (config_.candidate_skin > config_.skin) {
      if (!candidates_cover(scaled_positions, reach)) {
        candidates_.build(scaled_positions, radii, cell_.edges(), config_.candidate_skin + reach);
        candidate_reference_ = scaled_positions;
        candidate_edges_ = cell_.edges();
        candidate_padding_ = config_.candidate_skin + reach;
        ++candidate_build_count_;
      }
      spare_list_.build_from(candidates_, scaled_positions, radii, cell_.edges(), config_.skin + reach);
    } else {
      spare_list_.build(scaled_positions, radii, cell_.edges(), config_.skin + reach);
    }
    std::vector<std::int64_t>& from = history_source_;
    spare_list_.match(list_, from);
    std::vector<History>& next_history = spare_history_;
    next_history.resize(spare_list_.pair_count());
    for_ranges(from.size(), [&](std::size_t begin, std::size_t end) {
      for (std::size_t p = begin; p < end; ++p)
        next_history[p] = from[p] >= 0 ? history_[static_cast<std::size_t>(from[p])] : History{};
    });
    std::swap(list_, spare_list_);
    std::swap(history_, next_history);
    prepare_pairs();
    std::swap(reference_position_, scaled_positions);
    reference_edges_ = cell_.edges();
    max_displacement2_ = 0.0;
    ++rebuild_count_;
  }

  /// Calls body(begin, end) on contiguous ranges of [0, n) on the arena's threads, for loops whose
  /// results do not depend on the split (element-wise work, exact maxima).
  template <class Body>
  static void for_ranges(std::size_t n, Body&& body) {
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 1024),
                      [&](const tbb::blocked_range<std::size_t>& r) { body(r.begin(), r.end()); });
  }
  /// The largest of body(begin, end) ≥ 0 over contiguous ranges of [0, n) (0 when n = 0).
  template <class Body>
  static double max_over(std::size_t n, Body&& body) {
    return tbb::parallel_reduce(
        tbb::blocked_range<std::size_t>(0, n, 1024), 0.0,
        [&](const tbb::blocked_range<std::size_t>& r, double m) { return std::max(m, body(r.begin(), r.end())); },
        [](double a, double b) { return std::max(a, b); });
  }

  /// Whether the candidate list holds every pair within Ri + Rj + skin + reach of `scaled`
  /// (wrapped positions). A pair it lacks was farther than Ri + Rj + padding when it was built;
  /// the bound of needs_rebuild(), taken from the candidates' build, says how much closer it
  /// can have come since.
  [[nodiscard]] bool candidates_cover(const std::vector<Vec3>& scaled, double reach) const {
    if (candidates_.particle_count() != scaled.size() || candidate_reference_.size() != scaled.size()) return false;
    const Vec3& edges = cell_.edges();
    const double max2 = max_over(scaled.size(), [&](std::size_t begin, std::size_t end) {
      double m = 0.0;
      for (std::size_t i = begin; i < end; ++i) {
        Vec3 d = scaled[i] - candidate_reference_[i];
        d -= Vec3{std::nearbyint(d.x), std::nearbyint(d.y), std::nearbyint(d.z)};  // across a wrap
        m = std::max(m, norm2(hadamard(d, edges)));
      }
      return m;
    });
    return largest_approach(max2, candidate_edges_, 2.0 * max_radius_ + candidate_padding_) <
           candidate_padding_ - (config_.skin + reach);
  }

  /// Per-pair constants and force slots for the current list.
  void prepare_pairs() {
    const std::size_t n = size();
    const std::size_t pairs = list_.pair_count();
    // Lane arrays are padded to whole batches with copies of the last pair (read, never written).
    const std::size_t padded = (pairs + kLanes - 1) / kLanes * kLanes;
    pair_force_.assign(pairs + 1, Vec3{});  // the last slot stays zero: the gather's padding
    pair_first_.resize(padded);
    pair_second_.resize(padded);
    for (auto& axis : pair_shift_) axis.resize(padded);
    pair_effective_radius_.resize(padded);
    pair_effective_mass_.resize(padded);
    pair_sum_radii_.resize(padded);
    for_ranges(n, [&](std::size_t begin, std::size_t end) {
    for (std::size_t i = begin; i < end; ++i) {
      for (std::uint32_t p = list_.row_begin(i); p < list_.row_begin(i + 1); ++p) {
        const std::uint32_t j = list_.second(p);
        pair_first_[p] = static_cast<std::uint32_t>(i);
        pair_second_[p] = j;
        const ImageShift& shift = list_.shift(p);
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
    build_incidence();
    plan_chunks();
  }

  /// Entries of the gather: per particle its row pairs as 2p, then its column pairs as 2p + 1,
  /// padded with 2·zero_slot + 1 to a multiple of kGatherWidth.
  static constexpr std::uint32_t kGatherWidth = 4;
  void build_incidence() {
    const std::size_t n = size();
    const std::uint32_t zero_entry = static_cast<std::uint32_t>(2 * list_.pair_count() + 1);
    const std::uint32_t* row = list_.row_begins().data();
    const std::uint32_t* column_begin = list_.column_begin_data();
    const std::uint32_t* column = list_.column_pair_data();
    incidence_begin_.resize(n + 1);
    incidence_begin_[0] = 0;
    for (std::size_t i = 0; i < n; ++i) {
      const std::uint32_t count = (row[i + 1] - row[i]) + (column_begin[i + 1] - column_begin[i]);
      incidence_begin_[i + 1] = incidence_begin_[i] + (count + kGatherWidth - 1) / kGatherWidth * kGatherWidth;
    }
    incidence_.resize(incidence_begin_[n]);
    for_ranges(n, [&](std::size_t begin, std::size_t end) {
      for (std::size_t i = begin; i < end; ++i) {
        std::uint32_t* out = incidence_.data() + incidence_begin_[i];
        for (std::uint32_t p = row[i]; p < row[i + 1]; ++p) *out++ = 2 * p;
        for (std::uint32_t k = column_begin[i]; k < column_begin[i + 1]; ++k) *out++ = 2 * column[k] + 1;
        std::fill(out, incidence_.data() + incidence_begin_[i + 1], zero_entry);
      }
    });
  }

  // ---- the split of a step between threads (docs/performance.md, "Two threads") ----------------
  /// Pair batches per block: the unit of the pair loop's sums, fixed whatever the thread count.
  static constexpr std::size_t kBlockBatches = 64;
  /// Particles per span: the integration's unit of transfers.
  static constexpr std::size_t kSpanParticles = 256;
  /// Units (blocks, spans) ahead of the running one whose transfers a chunk has asked for.
  static constexpr std::size_t kTransferLead = 2;
  static constexpr std::size_t kDoublesPerRecord = 4;  ///< PositionRadius, VelocityMass
  static constexpr std::size_t kDoublesPerLine = 64 / sizeof(double);
  static constexpr std::size_t kDoublesPerForce = sizeof(Vec3) / sizeof(double);
  static std::size_t block_count(std::size_t batches) {
    return std::max<std::size_t>(1, (batches + kBlockBatches - 1) / kBlockBatches);
  }

  /// The records of one phase of a chunk that cross between cores, listed under the unit of work
  /// (a pair block, a span of particles) that first touches them. `reads` were written by another
  /// core since this one last read them; `writes` were read by another core since this one last
  /// wrote them.
  struct Transfers {
    std::vector<std::uint32_t> read_begin, reads;    ///< per unit + 1: its range of reads
    std::vector<std::uint32_t> write_begin, writes;  ///< per unit + 1: its range of writes
    [[nodiscard]] std::size_t units() const { return read_begin.empty() ? 0 : read_begin.size() - 1; }
    void clear() {  // no units
      read_begin.assign(1, 0);
      write_begin.assign(1, 0);
      reads.clear();
      writes.clear();
    }
    void close_unit() {
      read_begin.push_back(static_cast<std::uint32_t>(reads.size()));
      write_begin.push_back(static_cast<std::uint32_t>(writes.size()));
    }
    /// How far a phase has asked for its transfers.
    struct Cursor {
      std::uint32_t reads = 0, writes = 0;
    };
    /// Before the chunk runs `unit`: asks for every record that the units up to unit +
    /// kTransferLead touch, and for at least an even share of the whole list, so that the
    /// requests stay spread over the phase instead of bunched before the units that need them.
    /// read(record) and write(record) issue the prefetches; none waits for its data.
    template <class Read, class Write>
    void ask_before(std::size_t unit, Cursor& asked, Read&& read, Write&& write) const {
      const std::size_t count = units();
      if (count == 0) return;
      const std::size_t ahead = std::min(count, unit + 1 + kTransferLead);
      const auto due = [&](const std::vector<std::uint32_t>& begin) {
        const std::size_t even_share = (begin[count] * (unit + 1) + count - 1) / count;
        return static_cast<std::uint32_t>(std::max<std::size_t>(begin[ahead], even_share));
      };
      for (const std::uint32_t end = due(read_begin); asked.reads < end; ++asked.reads) read(reads[asked.reads]);
      for (const std::uint32_t end = due(write_begin); asked.writes < end; ++asked.writes) write(writes[asked.writes]);
    }
  };

  /// One thread's share of a step: a contiguous run of pair blocks and the particles whose rows
  /// start in it. A chunk's last pairs read the first particles of the next chunk, which then
  /// gather those pairs' forces (rows run forward in the spatial order, cyclically: row_lists), so
  /// every chunk has the same share of the records that cross. Those records were written or read
  /// on another core in the previous phase. Waiting for them one by one inside the force kernel or
  /// the gather would stall the chunk for each; instead the chunk asks for them with prefetches
  /// spread over the phase (Transfers::ask_before), and integrates its spans from the last to the
  /// first, so that the spans with transfers come last (on one thread, with no transfers,
  /// forward: the hardware prefetchers run on across spans). This only changes where data sit and
  /// the order of independent updates, never a result.
  struct WorkChunk {
    std::size_t block_begin = 0, block_end = 0;        ///< pair blocks [begin, end)
    std::size_t particle_begin = 0, particle_end = 0;  ///< particles integrated [begin, end)
    Transfers pair_phase;   ///< per block: particles (position, velocity) read; pair-force lines written
    Transfers integration;  ///< per span, in integration order: pair-force lines read; particles written
    [[nodiscard]] std::size_t spans() const {
      return (particle_end - particle_begin + kSpanParticles - 1) / kSpanParticles;
    }
    bool last_span_first = false;  ///< integration order: with transfers, from the last span to the first
    /// Particles of the integration's unit u.
    [[nodiscard]] std::pair<std::size_t, std::size_t> span(std::size_t unit) const {
      const std::size_t begin = particle_begin + (last_span_first ? spans() - 1 - unit : unit) * kSpanParticles;
      return {begin, std::min(particle_end, begin + kSpanParticles)};
    }
  };

  /// One chunk per thread, pair blocks split evenly; the transfers of each chunk's units.
  void plan_chunks() {
    const std::size_t n = size();
    const std::size_t pairs = list_.pair_count();
    const std::size_t blocks = block_count((pairs + kLanes - 1) / kLanes);
    const std::size_t count = std::min<std::size_t>(static_cast<std::size_t>(std::max(1, config_.threads)), blocks);
    const std::size_t pairs_per_block = kBlockBatches * kLanes;
    const std::uint32_t* row = list_.row_begins().data();
    const std::uint32_t* column_begin = list_.column_begin_data();
    const std::uint32_t* column = list_.column_pair_data();
    chunks_.resize(count);
    for (std::size_t c = 0; c < count; ++c) {
      WorkChunk& chunk = chunks_[c];
      chunk.block_begin = c * blocks / count;
      chunk.block_end = (c + 1) * blocks / count;
      const auto first_particle_from = [&](std::size_t block) {
        if (block >= blocks) return n;
        return static_cast<std::size_t>(std::lower_bound(row, row + n, block * pairs_per_block) - row);
      };
      chunk.particle_begin = c == 0 ? 0 : first_particle_from(chunk.block_begin);
      chunk.particle_end = c + 1 == count ? n : first_particle_from(chunk.block_end);
      chunk.pair_phase.clear();
      chunk.integration.clear();
      chunk.last_span_first = count > 1;
    }
    if (count == 1) return;  // nothing crosses
    const auto pair_range = [&](std::size_t block) {
      return std::pair{std::min(pairs, block * pairs_per_block), std::min(pairs, (block + 1) * pairs_per_block)};
    };
    const auto line_of = [](std::size_t pair, std::size_t component) {
      return static_cast<std::uint32_t>((kDoublesPerForce * pair + component) / kDoublesPerLine);
    };
    const std::size_t lines = (kDoublesPerForce * pair_force_.size() + kDoublesPerLine - 1) / kDoublesPerLine;
    // Reads: what each unit touches first of the records other chunks write.
    tbb::parallel_for(std::size_t{0}, count, [&](std::size_t c) {
      WorkChunk& chunk = chunks_[c];
      const auto remote_particle = [&](std::uint32_t i) { return i < chunk.particle_begin || i >= chunk.particle_end; };
      std::vector<std::uint8_t> seen(n, 0);
      for (std::size_t b = chunk.block_begin; b < chunk.block_end; ++b) {
        const auto [begin, end] = pair_range(b);
        for (std::size_t p = begin; p < end; ++p)
          for (const std::uint32_t i : {pair_first_[p], pair_second_[p]})
            if (remote_particle(i) && !std::exchange(seen[i], 1)) chunk.pair_phase.reads.push_back(i);
        chunk.pair_phase.close_unit();
      }
      const std::size_t own_begin = pair_range(chunk.block_begin).first, own_end = pair_range(chunk.block_end - 1).second;
      std::vector<std::uint8_t> seen_line(lines, 0);
      const auto add_force = [&](std::uint32_t p) {
        if (p >= own_begin && p < own_end) return;
        for (const std::uint32_t line : {line_of(p, 0), line_of(p, kDoublesPerForce - 1)})
          if (!std::exchange(seen_line[line], 1)) chunk.integration.reads.push_back(line);
      };
      for (std::size_t u = 0; u < chunk.spans(); ++u) {
        const auto [begin, end] = chunk.span(u);
        for (std::size_t i = begin; i < end; ++i) {
          for (std::uint32_t p = row[i]; p < row[i + 1]; ++p) add_force(p);
          for (std::uint32_t k = column_begin[i]; k < column_begin[i + 1]; ++k) add_force(column[k]);
        }
        chunk.integration.close_unit();
      }
    });
    // Writes: the records each unit writes that another chunk reads.
    std::vector<std::uint8_t> read_elsewhere(n, 0), line_read_elsewhere(lines, 0);
    for (const WorkChunk& chunk : chunks_) {
      for (const std::uint32_t i : chunk.pair_phase.reads) read_elsewhere[i] = 1;
      for (const std::uint32_t line : chunk.integration.reads) line_read_elsewhere[line] = 1;
    }
    tbb::parallel_for(std::size_t{0}, count, [&](std::size_t c) {
      WorkChunk& chunk = chunks_[c];
      std::vector<std::uint32_t>& writes = chunk.pair_phase.writes;
      for (std::size_t b = chunk.block_begin; b < chunk.block_end; ++b) {
        const auto [begin, end] = pair_range(b);
        if (begin < end) {
          // A line shared with the previous block was listed there.
          const std::uint32_t first = line_of(begin, 0), last = line_of(end - 1, kDoublesPerForce - 1);
          for (std::uint32_t line = first; line <= last; ++line)
            if (line_read_elsewhere[line] && (writes.empty() || writes.back() < line)) writes.push_back(line);
        }
        chunk.pair_phase.close_unit();
      }
      for (std::size_t u = 0; u < chunk.spans(); ++u) {
        const auto [begin, end] = chunk.span(u);
        for (std::size_t i = begin; i < end; ++i)
          if (read_elsewhere[i]) chunk.integration.writes.push_back(static_cast<std::uint32_t>(i));
        chunk.integration.close_unit();
      }
    });
  }

  /// Runs the pair blocks (kBlockBatches batches each: a split of the pairs that does not depend
  /// on the thread count) chunk by chunk on the arena's threads, then adds the blocks' sums in
  /// block order: the sums have the same bits on any thread count.
  template <class Body>
  void parallel_blocks(std::size_t batches, Body&& body) {
    const std::size_t blocks = block_count(batches);
    block_sums_.assign(blocks, BlockSums{});
    const double* positions = reinterpret_cast<const double*>(position_.data());
    const double* velocities = reinterpret_cast<const double*>(velocity_.data());
    const double* pair_forces = reinterpret_cast<const double*>(pair_force_.data());
    tbb::parallel_for(
        tbb::blocked_range<std::size_t>(0, chunks_.size(), 1),
        [&](const tbb::blocked_range<std::size_t>& r) {
          for (std::size_t c = r.begin(); c != r.end(); ++c) {
            const WorkChunk& chunk = chunks_[c];
            typename Transfers::Cursor asked;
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
            }
          }
        },
        tbb::static_partitioner());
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

  /// Records the bonds that broke in this step's pair loop, in pair order, and clears the flags.
  void collect_breaks() {
    for (std::size_t i = 0; i < size(); ++i) {
      for (std::uint32_t p = list_.row_begin(i); p < list_.row_begin(i + 1); ++p) {
        History& h = history_[p];
        if (!h.just_broke) continue;
        const std::uint32_t j = list_.second(p);
        BondBreakEvent event;
        event.step = step_count_ + 1;
        event.particle_i = original_index_[i];
        event.particle_j = original_index_[j];
        // At the break point the JKR force is at its tensile extreme, −Fnc (docs/model.md#cement-bond).
        event.normal_force = -law_.jkr(pair_effective_radius_[p]).critical_force();
        event.tangential_force = norm(h.tangential_force);
        event.overlap = h.break_overlap;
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
  tbb::task_arena arena_;
  double max_radius_ = 0.0;
  double min_radius_ = 0.0;

  // hot particle state (indexed in spatial order)
  std::vector<PositionRadius> position_;
  std::vector<VelocityMass> velocity_;
  std::vector<Vec3> force_;
  std::vector<double> inverse_mass_;
  // cold particle state
  std::vector<std::uint32_t> original_index_;

  // pairs
  VerletList list_;
  VerletList spare_list_;
  VerletList candidates_;                  ///< superset of the list, with candidate_skin
  std::vector<Vec3> candidate_reference_;  ///< wrapped scaled positions at its build
  Vec3 candidate_edges_;                   ///< m
  double candidate_padding_ = 0.0;         ///< candidate_skin + reach of its build, m
  std::vector<History> history_;
  // rebuild buffers, kept to reuse their memory
  std::vector<History> spare_history_;
  std::vector<Vec3> spare_reference_;
  std::vector<double> list_radii_;
  std::vector<std::int64_t> history_source_;  ///< per new pair: its index in the old list, or −1
  std::vector<Vec3> pair_force_;             ///< one per pair, then one zero slot
  std::vector<std::uint32_t> incidence_begin_;  ///< per particle + 1: its range of incidence_
  std::vector<std::uint32_t> incidence_;        ///< the gather's entries (build_incidence)
  std::vector<std::uint32_t> pair_first_;
  std::vector<std::uint32_t> pair_second_;
  std::vector<double> pair_shift_[3];
  std::vector<double> pair_effective_radius_;
  std::vector<double> pair_effective_mass_;
  std::vector<double> pair_sum_radii_;

  // neighbour-list upkeep
  std::vector<Vec3> reference_position_;
  Vec3 reference_edges_;
  double list_range_ = 0.0;
  double max_displacement2_ = 0.0;
  std::vector<double> displacement_chunk_max_;
  Vec3 last_deformation_rate_;

  std::int64_t step_count_ = 0;
  std::int64_t rebuild_count_ = 0;
  std::int64_t candidate_build_count_ = 0;

  // bond accounting (laws that can break)
  std::vector<BondBreakEvent> breaks_;
  std::int64_t broken_bonds_ = 0;

  std::vector<WorkChunk> chunks_;

  // per-step sums for the servo
  std::vector<BlockSums> block_sums_;
  Vec3 contact_stress_;
  Vec3 affine_stiffness_;
};

}  // namespace triax
