#pragma once
// "The peak is passed and confirmed" (docs/early-stop.md): the stated rule by which a shear that
// only has to give its peak strength (case knob `fidelity.shear_stop = "after_peak"`) ends before
// final_axial_strain. It reads the shear's recorded series, q against εa, row by row — the same
// rows summarize_shear takes the peak from — so the stopped run's rows are a prefix of the full
// run's and its peak is the full run's peak whenever q does not climb back above it later.
#include <cstdint>
#include <limits>
#include <string>

namespace triax {

/// The rule's numbers, chosen on 27 shear curves of the reference study at paper fidelity and the
/// 8 of the quick study (docs/early-stop.md): there, no excursion of q below 0.90 × its running max
/// that was followed by a new max lasted longer than 0.022 of strain (14 rows), nor more than one
/// row on the quick study's coarse series; below 0.95 × the max, one lasted 0.049.
struct PeakConfirmation {
  double drop = 0.10;            ///< q must stay below (1 − drop) × the running max of q, dimensionless
  double strain_window = 0.03;   ///< over at least this axial true strain since the last row at or above it
  std::int64_t rows = 3;         ///< and over at least this many recorded rows
  double minimum_strain = 0.05;  ///< never before this axial true strain (the yield transient of a cemented sample)
};

/// The numbers every after_peak case uses; they enter its canonical text (case_description.cpp).
inline constexpr PeakConfirmation kPeakConfirmation{};

/// The rule's state over one shear: fed every recorded row in order, from the first (εa = 0).
/// Plain data: a resumed run rebuilds it by feeding the rows its checkpoint holds.
class PeakWatch {
 public:
  /// Takes the next row (axial true strain, deviator stress q in Pa); true when, with this row,
  /// the peak is passed and confirmed under `rule`.
  bool add(double axial_strain, double deviator_stress, const PeakConfirmation& rule = kPeakConfirmation) {
    if (deviator_stress > running_max_) {
      running_max_ = deviator_stress;
      running_max_strain_ = axial_strain;
      last_high_strain_ = axial_strain;
      rows_below_ = 0;
    } else if (deviator_stress >= (1.0 - rule.drop) * running_max_) {
      last_high_strain_ = axial_strain;
      rows_below_ = 0;
    } else {
      ++rows_below_;
    }
    return running_max_ > 0.0 && axial_strain >= rule.minimum_strain && rows_below_ >= rule.rows &&
           axial_strain - last_high_strain_ >= rule.strain_window;
  }

  /// max q of the rows so far, Pa (−∞ before the first row)
  [[nodiscard]] double running_max() const { return running_max_; }
  /// εa of the first row at that max
  [[nodiscard]] double running_max_strain() const { return running_max_strain_; }
  /// consecutive rows, up to the last one, below (1 − drop) × the running max
  [[nodiscard]] std::int64_t rows_below() const { return rows_below_; }

 private:
  double running_max_ = -std::numeric_limits<double>::infinity();
  double running_max_strain_ = 0.0;
  double last_high_strain_ = 0.0;  ///< εa of the last row with q ≥ (1 − drop) × running max
  std::int64_t rows_below_ = 0;
};

}  // namespace triax
