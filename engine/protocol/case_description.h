#pragma once
// What one triaxial test is (docs/model.md#protocol), as a study file or a case file describes it. Plain
// data: the runner (protocol/triaxial_run.h) executes it; canonical_text() is what its cache key
// hashes.
#include <cstdint>
#include <string>
#include <vector>

#include "engine/contact/bonded_hertz_mindlin.h"
#include "engine/material/material.h"
#include "engine/material/psd.h"

namespace triax {

enum class DensityClass { loose, medium_dense };

/// "loose" or "medium_dense"
const char* to_string(DensityClass density);

/// Where the shear ends (docs/early-stop.md).
enum class ShearStop {
  final_strain,  ///< at final_axial_strain: the peak and the critical state
  after_peak,    ///< once the peak is passed and confirmed (PeakConfirmation), at the latest at final_axial_strain
};

/// "final_strain" or "after_peak", as in a case file
const char* to_string(ShearStop stop);

/// The knobs that trade accuracy for speed (docs/model.md#speed-and-accuracy).
struct Fidelity {
  std::string preset = "paper";        ///< name of the preset the knobs came from
  std::int64_t particle_count = 5206;  ///< spheres in the cell
  double time_step_factor = 0.2;       ///< c in Δt = c · Δt_R of stages 1–5, dimensionless
  /// c of the shear (stage 6), dimensionless; 0: time_step_factor. The prepared sample and the
  /// isotropic stages do not depend on it. The paper preset's is chosen by the measured time-step
  /// study (docs/fidelity.md#the-time-step-factor).
  double shear_time_step_factor = 0.5;
  double shear_strain_rate = 1e-4;   ///< axial true strain rate of the shear, 1/s
  double final_axial_strain = 0.46;  ///< true axial strain where the shear stops
  /// Preparation (stages 2–5): the servo's strain-rate cap comes from this inertial number.
  double preparation_inertial_number = 1e-2;           ///< dimensionless
  std::int64_t first_compression_min_steps = 20000;    ///< stage 2 runs at least this many steps
  std::int64_t first_compression_max_steps = 1000000;  ///< and stops here if never steady
  std::int64_t equilibration_steps = 5000;             ///< steps of the steadiness window of each stage
  /// Where the shear ends; after_peak gives the peak but no critical state. Only after_peak enters
  /// the canonical text, so the keys of cases that run to the final strain are those of before.
  ShearStop shear_stop = ShearStop::final_strain;
};

/// Axial strain between the shear's rows unless a case sets it: 460 rows over the paper's 0.46.
inline constexpr double kDefaultShearRecordStrain = 1e-3;
/// The fewest rows a shear to its final strain may record: a curve fine enough to locate a peak.
inline constexpr double kMinimumShearRows = 100;

struct CaseDescription {
  std::string name;  ///< label (not part of the physics key)
  Material material;
  ParticleSizeDistribution psd = ParticleSizeDistribution::reference();
  DensityClass density = DensityClass::loose;
  double generation_friction = 0.3;      ///< μ in stages 1–3 (0.3 loose, 0.1 medium dense)
  double shear_friction = 0.3;           ///< μ from stage 4 on
  double bond_strength = 0.0;            ///< Γ, J/m² (0 = uncemented)
  double confining_pressure = 300e3;     ///< σc, Pa
  std::uint64_t seed = 1;                ///< generation RNG seed
  double initial_solid_fraction = 0.45;  ///< of the generated gas
  double first_pressure = 10e3;          ///< stage 2 target mean stress, Pa
  double bonding_pressure = 80e3;        ///< stage 3–4 target mean stress, Pa
  double damping_fraction = 0.05;        ///< docs/model.md#damping
  double damping_frequency = 0.5;        ///< docs/model.md#damping, 1/s
  /// Spheres rotate in every stage before the shear, which drops their spins and keeps rotations
  /// locked (docs/model.md#rotation). Only `true` enters the key texts.
  bool preparation_rotation = false;
  /// Standard deviation of each velocity component of the generated gas, m/s (0 = at rest):
  /// the agitation that, with generation_friction, sets the bond count (docs/preparation.md).
  double gas_velocity = 0.0;
  /// e at the start of shear the preparation aims at (docs/preparation.md); 0 = no target.
  double target_void_ratio = 0.0;
  /// Bonds the bonding event creates (touching pairs of the prepared sample); 0 = no target.
  std::int64_t target_bonds = 0;
  /// e the trim aims at is target_void_ratio + this: the mean fall of e from the prepared sample to
  /// the start of shear (bonding and compression to σc), docs/preparation.md.
  double target_void_ratio_offset = 0.004;
  /// The Coulomb cap of a bonded pair's tangential force (docs/model.md#tangential-force): the
  /// adhesive one, the law that reproduces the paper's trends with Γ (docs/reference-study.md).
  BondedSlidingLimit bonded_sliding_limit = BondedSlidingLimit::adhesive;
  Fidelity fidelity;
  std::vector<double> snapshot_strains;  ///< axial strains of shear where particles are saved
  std::int64_t record_interval = 0;      ///< steps between rows of the isotropic stages (0 = every 1000 steps)
  /// Axial true strain between rows of the shear: the resolution of its curves, its peak and its
  /// critical-state window (docs/analysis.md). Part of the case's key.
  double shear_record_strain = kDefaultShearRecordStrain;
  /// A packing to start from instead of generating and preparing one (docs/case-file.md,
  /// packing_file): the path of a CSV or LAMMPS data file as the packing reader reads it, and
  /// SHA-256 of its bytes. The hash is in the key, the path is not. Empty: the case generates its
  /// sample.
  std::string packing_file;
  std::string packing_sha256;

  /// β of docs/model.md#damping
  [[nodiscard]] double damping_beta() const;
  /// Edge of the cubic generation cell, m
  [[nodiscard]] double generation_cell_edge() const;
  /// Δt = c · Δt_R of the smallest sphere, s
  [[nodiscard]] double time_step() const;
  /// Δt of the shear, s: shear_time_step_factor's (time_step_factor's when it is 0).
  [[nodiscard]] double shear_time_step() const;
  /// Steps between rows of the shear: shear_record_strain / (ε̇ Δt), at least 1. The axial strain
  /// grows by exactly ε̇ Δt per step, so the rows fall on a grid of strain.
  [[nodiscard]] std::int64_t shear_record_interval() const;
  /// Neighbour-list skin of the case's scenes, m: kSkinPerMinDiameter of the smallest diameter.
  [[nodiscard]] double neighbour_skin() const;
  /// The case starts from a given packing (stages 1–3 are not run).
  [[nodiscard]] bool starts_from_packing() const { return !packing_sha256.empty(); }
  /// The preparation has a void-ratio target (docs/preparation.md).
  [[nodiscard]] bool has_void_ratio_target() const { return target_void_ratio > 0.0; }
  /// The void ratio the friction trim brings the prepared sample to: target + offset.
  [[nodiscard]] double trim_void_ratio() const { return target_void_ratio + target_void_ratio_offset; }

  /// Canonical text of everything the prepared sample (stages 1–4 up to the bonding moment)
  /// depends on: density class, seed, PSD, material, generation and preparation knobs.
  [[nodiscard]] std::string preparation_canonical_text() const;
  /// Canonical text of everything the whole case depends on (preparation + Γ, σc, shear).
  [[nodiscard]] std::string case_canonical_text() const;
};

/// Canonical text of everything the prepared sample (stages 1–4 up to the bonding moment) depends
/// on: the model version, density class, seed, PSD, material, generation and preparation knobs.
/// Fails to compile when a field of the description is neither in a key text nor marked as not
/// physics (case_description.cpp).
std::string preparation_key_text(const CaseDescription& description);
/// Canonical text of everything the whole case depends on (preparation + Γ, σc, shear).
std::string case_key_text(const CaseDescription& description);
/// The cache key of the prepared sample: 64 hex digits of SHA-256("preparation\n" + text).
std::string preparation_key(const CaseDescription& description);
/// The cache key of the case: 64 hex digits of SHA-256("case\n" + text), the key of its node in
/// a study's stage graph and its database rows.
std::string case_key(const CaseDescription& description);

/// Neighbour-list skin over the smallest sphere diameter, for every scene of a case.
inline constexpr double kSkinPerMinDiameter = 0.05;

/// The version of the model: part of every cache key; bump when results would change.
inline constexpr const char* kModelVersion = "triax-model-5";

}  // namespace triax
