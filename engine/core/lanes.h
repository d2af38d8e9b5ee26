#pragma once
// Lane-generic arithmetic: the contact kernels are written once over a number type `Real` that is
// either `double` (one contact) or `LaneReal` (a SIMD batch of contacts). Both instantiations
// execute the same IEEE operations in the same order, so they give the same bits.
#include <cmath>
#include <experimental/simd>
#if defined(__AVX512F__)
#include <immintrin.h>
#endif

namespace triax {

namespace stdx = std::experimental;
/// The widest SIMD vector of doubles of the build target (8 lanes with AVX-512).
using LaneReal = stdx::native_simd<double>;
using LaneMask = LaneReal::mask_type;
inline constexpr int kLanes = static_cast<int>(LaneReal::size());

inline double select(bool mask, double if_true, double if_false) { return mask ? if_true : if_false; }
inline LaneReal select(const LaneMask& mask, const LaneReal& if_true, const LaneReal& if_false) {
  LaneReal out = if_false;
  stdx::where(mask, out) = if_true;
  return out;
}
inline double square_root(double x) { return std::sqrt(x); }
inline LaneReal square_root(const LaneReal& x) { return stdx::sqrt(x); }
inline double maximum(double a, double b) { return a < b ? b : a; }
inline LaneReal maximum(const LaneReal& a, const LaneReal& b) { return select(a < b, b, a); }
/// a·b rounded to a double before any use, never fused with a following sum into one FMA: where a
/// kernel's bits were fixed with the product rounded on its own (the AVX-512 instruction is an
/// opaque builtin to the compiler's contraction; a plain product elsewhere).
inline LaneReal rounded_product(const LaneReal& a, const LaneReal& b) {
#if defined(__AVX512F__)
  if constexpr (kLanes == 8)
    return LaneReal(_mm512_mul_round_pd(static_cast<__m512d>(a), static_cast<__m512d>(b), _MM_FROUND_CUR_DIRECTION));
#endif
  return a * b;
}
/// a·b + c, rounded once where the target has FMA (twice where it has none), on one contact and on
/// lanes alike: where a kernel's scalar and lane forms must round the same, since the compiler's
/// own contraction of a plain a·b + c may differ between the two.
inline double multiply_add(double a, double b, double c) {
#if defined(__FMA__)
  return std::fma(a, b, c);
#else
  return a * b + c;
#endif
}
inline LaneReal multiply_add(const LaneReal& a, const LaneReal& b, const LaneReal& c) {
#if defined(__AVX512F__)
  if constexpr (kLanes == 8)
    return LaneReal(_mm512_fmadd_pd(static_cast<__m512d>(a), static_cast<__m512d>(b), static_cast<__m512d>(c)));
#endif
#if defined(__FMA__)
  return stdx::fma(a, b, c);
#else
  return a * b + c;
#endif
}
/// An approximation of x^(1/4) (x ≥ 0; 0 at 0) to ~1e-4 relative, for the start of an iteration
/// that converges from there: two 14-bit reciprocal square roots where the target has AVX-512 (a
/// few cycles; the instruction's result is specified to the bit, the same on one contact and on
/// lanes), else two square roots.
inline double approximate_fourth_root(double x) {
#if defined(__AVX512F__)
  if constexpr (kLanes == 8) {
    const __m128d inverse_root = _mm_rsqrt14_sd(_mm_setzero_pd(), _mm_set_sd(x));
    return _mm_cvtsd_f64(_mm_rsqrt14_sd(_mm_setzero_pd(), inverse_root));
  }
#endif
  return std::sqrt(std::sqrt(x));
}
inline LaneReal approximate_fourth_root(const LaneReal& x) {
#if defined(__AVX512F__)
  if constexpr (kLanes == 8) return LaneReal(_mm512_rsqrt14_pd(_mm512_rsqrt14_pd(static_cast<__m512d>(x))));
#endif
  return stdx::sqrt(stdx::sqrt(x));
}
/// An approximation of 1/x to ~1e-8 relative (x finite, non-zero), for a step whose own error is
/// far larger: a 14-bit reciprocal refined by one Newton step where the target has AVX-512 (it
/// keeps the divider free), else the division.
inline double approximate_reciprocal(double x) {
#if defined(__AVX512F__)
  if constexpr (kLanes == 8) {
    const double estimate = _mm_cvtsd_f64(_mm_rcp14_sd(_mm_setzero_pd(), _mm_set_sd(x)));
    return multiply_add(estimate, multiply_add(-x, estimate, 1.0), estimate);
  }
#endif
  return 1.0 / x;
}
inline LaneReal approximate_reciprocal(const LaneReal& x) {
#if defined(__AVX512F__)
  if constexpr (kLanes == 8) {
    const LaneReal estimate(_mm512_rcp14_pd(static_cast<__m512d>(x)));
    return multiply_add(estimate, multiply_add(-x, estimate, LaneReal(1.0)), estimate);
  }
#endif
  return LaneReal(1.0) / x;
}
/// True when the condition holds in at least one lane.
inline bool any_lane(bool mask) { return mask; }
inline bool any_lane(const LaneMask& mask) { return stdx::any_of(mask); }

/// A 3-vector over `Real`.
template <class Real>
struct Vec3Of {
  Real x, y, z;
};
template <class Real>
inline Vec3Of<Real> operator+(const Vec3Of<Real>& a, const Vec3Of<Real>& b) {
  return {a.x + b.x, a.y + b.y, a.z + b.z};
}
template <class Real>
inline Vec3Of<Real> operator-(const Vec3Of<Real>& a, const Vec3Of<Real>& b) {
  return {a.x - b.x, a.y - b.y, a.z - b.z};
}
template <class Real>
inline Vec3Of<Real> operator*(const Vec3Of<Real>& a, const Real& s) {
  return {a.x * s, a.y * s, a.z * s};
}
template <class Real>
inline Real dot(const Vec3Of<Real>& a, const Vec3Of<Real>& b) {
  return a.x * b.x + a.y * b.y + a.z * b.z;
}
template <class Real>
inline Vec3Of<Real> cross(const Vec3Of<Real>& a, const Vec3Of<Real>& b) {
  return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}

}  // namespace triax
