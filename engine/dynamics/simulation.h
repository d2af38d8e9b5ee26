#pragma once
// The DEM loop for one periodic scene and one contact law: neighbour list upkeep, the pair force
// loop (periodic images, affine relative velocity, action–reaction), and leapfrog (velocity-Verlet
// equivalent) integration of the fluctuating velocities. Rotations are locked: no angular state.
//
// Determinism: the pair loop writes only per-pair slots; each particle then gathers its pair
// forces in a fixed order. No floating-point sum depends on how TBB splits the work, so the bits
// are the same on any thread count.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <functional>
#include <stdexcept>
#include <vector>

#include <fmt/format.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include "engine/cell/periodic_cell.h"
#include "engine/contact/contact_kinematics.h"
#include "engine/core/vec3.h"
#include "engine/material/material.h"
#include "engine/neighbour/verlet_list.h"
#include "engine/particles/packing.h"

namespace triax {

struct SimulationConfig {
  double time_step = 0.0;   ///< Δt, s
  double skin = 0.0;        ///< Verlet skin added to the interaction range, m
  int threads = 1;          ///< TBB worker threads for this scene (≥ 1)
  bool spatial_sort = true; ///< reorder particles by cell-list bin at start (cache locality)
};

/// Thrown when the state stops being finite (a blow-up).
class NumericalBlowUp : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

template <class Law>
class Simulation {
 public:
  using History = typename Law::History;

  Simulation(const Packing& packing, const Material& material, Law law, SimulationConfig config)
      : law_(law), config_(config), cell_(packing.cell_edges),
        arena_(std::max(1, config.threads)) {
    if (!(config_.time_step > 0.0)) throw std::invalid_argument("time step must be positive");
    if (!(config_.skin > 0.0)) throw std::invalid_argument("neighbour skin must be positive");
    const std::size_t n = packing.size();
    if (packing.positions.size() != n) throw std::invalid_argument("packing: positions and radii differ in count");
    std::vector<Vec3> scaled(n);
    for (std::size_t i = 0; i < n; ++i) scaled[i] = wrap(to_scaled(packing.positions[i]));
    max_radius_ = max_radius(packing);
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

  // ---- driving ---------------------------------------------------------------------------------
  /// True strain rates of the cell, compression positive, 1/s.
  void set_true_strain_rates(const Vec3& rates) { cell_.set_true_strain_rates(rates); }
  void set_law(const Law& law) { law_ = law; }
  [[nodiscard]] const Law& law() const { return law_; }
  [[nodiscard]] double time_step() const { return config_.time_step; }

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
  struct PositionRadius {
    double x, y, z;   ///< scaled position, cell units
    double radius;    ///< m
  };
  struct VelocityMass {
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
    compute_pair_forces();
    integrate();
    ++step_count_;
    if (needs_rebuild()) rebuild_list();
  }

  void compute_pair_forces() {
    const Vec3 edges = cell_.edges();
    const Vec3 rate = last_deformation_rate_;
    const double dt = config_.time_step;
    const auto* pos = position_.data();
    const auto* vel = velocity_.data();
    const std::uint32_t* row = list_.row_begins().data();
    const std::uint32_t* second = list_.seconds().data();
    const ImageShift* shift = list_.shifts().data();
    History* history = history_.data();
    Vec3* pair_force = pair_force_.data();
    const Law law = law_;
    const std::size_t n = size();
    parallel_rows(n, [&](std::size_t begin, std::size_t end) {
      for (std::size_t i = begin; i < end; ++i) {
        const PositionRadius pi = pos[i];
        for (std::uint32_t p = row[i]; p < row[i + 1]; ++p) {
          const std::uint32_t j = second[p];
          const PositionRadius pj = pos[j];
          const ImageShift s = shift[p];
          const Vec3 l{(pj.x - pi.x + s.x) * edges.x, (pj.y - pi.y + s.y) * edges.y,
                       (pj.z - pi.z + s.z) * edges.z};
          const double distance2 = norm2(l);
          const double contact_distance = pi.radius + pj.radius + Law::reach(history[p]);
          if (distance2 >= contact_distance * contact_distance) {
            Law::separate(history[p]);
            pair_force[p] = Vec3{};
            continue;
          }
          const double distance = std::sqrt(distance2);
          const double overlap = pi.radius + pj.radius - distance;
          if (!Law::interacts(overlap, history[p])) {
            Law::separate(history[p]);
            pair_force[p] = Vec3{};
            continue;
          }
          const Vec3 normal = l * (1.0 / distance);
          const VelocityMass& vi = vel[i];
          const VelocityMass& vj = vel[j];
          ContactKinematics contact;
          contact.overlap = overlap;
          contact.normal = normal;
          contact.relative_velocity = vj.velocity - vi.velocity + hadamard(rate, l);
          contact.effective_radius = pi.radius * pj.radius / (pi.radius + pj.radius);
          contact.effective_mass = vi.mass * vj.mass / (vi.mass + vj.mass);
          pair_force[p] = law.force_on_first(contact, history[p], dt);
        }
      }
    });
  }

  void integrate() {
    const double dt = config_.time_step;
    cell_.advance(0.5 * dt);
    const Vec3 mid_edges = cell_.edges();
    cell_.advance(0.5 * dt);
    const Vec3 inverse_mid{dt / mid_edges.x, dt / mid_edges.y, dt / mid_edges.z};
    last_deformation_rate_ = cell_.deformation_rate();
    const std::uint32_t* row = list_.row_begins().data();
    const std::uint32_t* column = list_.column_pair_data();
    const Vec3* pair_force = pair_force_.data();
    auto* pos = position_.data();
    auto* vel = velocity_.data();
    Vec3* force = force_.data();
    const double* inverse_mass = inverse_mass_.data();
    const auto* reference = reference_position_.data();
    const std::size_t n = size();
    const Vec3 edges = cell_.edges();
    const std::size_t chunks = displacement_chunk_max_.size();
    const std::size_t chunk_size = (n + chunks - 1) / chunks;
    // Displacement bound for the rebuild check: max over particles of |L ⊙ (s − s_ref)|².
    tbb::parallel_for(
        tbb::blocked_range<std::size_t>(0, chunks, 1),
        [&](const tbb::blocked_range<std::size_t>& r) {
          for (std::size_t c = r.begin(); c != r.end(); ++c) {
            double max2 = 0.0;
            const std::size_t end = std::min(n, (c + 1) * chunk_size);
            for (std::size_t i = c * chunk_size; i < end; ++i) {
              Vec3 f = force[i] = gather(i, row, column, pair_force);
              VelocityMass& v = vel[i];
              v.velocity += f * (inverse_mass[i] * dt);
              PositionRadius& x = pos[i];
              x.x += v.velocity.x * inverse_mid.x;
              x.y += v.velocity.y * inverse_mid.y;
              x.z += v.velocity.z * inverse_mid.z;
              const Vec3 d{(x.x - reference[i].x) * edges.x, (x.y - reference[i].y) * edges.y,
                           (x.z - reference[i].z) * edges.z};
              max2 = std::max(max2, norm2(d));
            }
            displacement_chunk_max_[c] = max2;
          }
        },
        tbb::static_partitioner());
    max_displacement2_ = *std::max_element(displacement_chunk_max_.begin(), displacement_chunk_max_.end());
    if (!std::isfinite(max_displacement2_)) {
      throw NumericalBlowUp(fmt::format("non-finite particle state at step {}", step_count_ + 1));
    }
  }

  Vec3 gather(std::size_t i, const std::uint32_t* row, const std::uint32_t* column,
              const Vec3* pair_force) const {
    Vec3 f{};
    for (std::uint32_t p = row[i]; p < row[i + 1]; ++p) f += pair_force[p];
    const std::uint32_t* column_begin = list_.column_begin_data();
    for (std::uint32_t k = column_begin[i]; k < column_begin[i + 1]; ++k) f -= pair_force[column[k]];
    return f;
  }

  [[nodiscard]] bool needs_rebuild() const {
    // A pair outside the list at the last build was farther than Ri + Rj + reach + skin. Its
    // distance has shrunk by at most 2 max|δ| (fluctuating motion) plus (1 − λmin)·(its
    // distance), λ = L/L_ref per axis, so the list stays complete while that sum is below the skin.
    const Vec3& edges = cell_.edges();
    double stretch_min = 1.0;
    for (int k = 0; k < 3; ++k) stretch_min = std::min(stretch_min, edges[k] / reference_edges_[k]);
    const double affine = (1.0 - stretch_min) * (list_range_ + config_.skin);
    return 2.0 * std::sqrt(max_displacement2_) + affine >= config_.skin;
  }

  void rebuild_list() {
    cell_.require_thickness(interaction_range());
    const std::size_t n = size();
    std::vector<Vec3> scaled_positions(n);
    for (std::size_t i = 0; i < n; ++i) {
      const Vec3 s = wrap({position_[i].x, position_[i].y, position_[i].z});
      position_[i].x = s.x;
      position_[i].y = s.y;
      position_[i].z = s.z;
      scaled_positions[i] = s;
    }
    std::vector<double> radii(n);
    for (std::size_t i = 0; i < n; ++i) radii[i] = position_[i].radius;
    double reach = 0.0;
    for (const History& h : history_) reach = std::max(reach, Law::reach(h));
    list_range_ = 2.0 * max_radius_ + reach;
    VerletList next;
    next.build(scaled_positions, radii, cell_.edges(), config_.skin + reach);
    const std::vector<std::int64_t> from = next.match(list_);
    std::vector<History> next_history(next.pair_count(), History{});
    for (std::size_t p = 0; p < from.size(); ++p)
      if (from[p] >= 0) next_history[p] = history_[static_cast<std::size_t>(from[p])];
    list_ = std::move(next);
    history_ = std::move(next_history);
    pair_force_.assign(list_.pair_count(), Vec3{});
    reference_position_ = std::move(scaled_positions);
    reference_edges_ = cell_.edges();
    max_displacement2_ = 0.0;
    displacement_chunk_max_.assign(static_cast<std::size_t>(std::max(1, config_.threads)) * 4, 0.0);
    ++rebuild_count_;
  }

  /// Splits [0, n) into a fixed number of contiguous row blocks, run on the arena's threads.
  template <class Body>
  void parallel_rows(std::size_t n, Body&& body) {
    const std::size_t blocks = static_cast<std::size_t>(std::max(1, config_.threads)) * 4;
    const std::size_t size = (n + blocks - 1) / blocks;
    tbb::parallel_for(
        tbb::blocked_range<std::size_t>(0, blocks, 1),
        [&](const tbb::blocked_range<std::size_t>& r) {
          for (std::size_t b = r.begin(); b != r.end(); ++b) body(b * size, std::min(n, (b + 1) * size));
        },
        tbb::static_partitioner());
  }

  Law law_;
  SimulationConfig config_;
  PeriodicCell cell_;
  tbb::task_arena arena_;
  double max_radius_ = 0.0;

  // hot particle state (indexed in spatial order)
  std::vector<PositionRadius> position_;
  std::vector<VelocityMass> velocity_;
  std::vector<Vec3> force_;
  std::vector<double> inverse_mass_;
  // cold particle state
  std::vector<std::uint32_t> original_index_;

  // pairs
  VerletList list_;
  std::vector<History> history_;
  std::vector<Vec3> pair_force_;

  // neighbour-list upkeep
  std::vector<Vec3> reference_position_;
  Vec3 reference_edges_;
  double list_range_ = 0.0;
  double max_displacement2_ = 0.0;
  std::vector<double> displacement_chunk_max_;
  Vec3 last_deformation_rate_;

  std::int64_t step_count_ = 0;
  std::int64_t rebuild_count_ = 0;
};

}  // namespace triax
