#pragma once
// Loads and stores between SIMD lanes and arrays of small records of doubles: the gathers of the
// pair loop (particle records by index, per-pair records by position) and the transposes that
// move a full batch of records in a few contiguous loads. With AVX-512 (8 lanes) they use the
// hardware gathers and permutes, with AVX2 (4 lanes) a 4 × 4 transpose for 4-double records;
// elsewhere lane by lane. Either way each lane gets the same
// double, so the choice never changes a bit of a result.
#include <algorithm>
#include <array>
#include <cstddef>
#include <cstdint>
#if defined(__AVX2__) || defined(__AVX512F__)
#include <immintrin.h>
#endif

#include "engine/core/lanes.h"

namespace triax {

/// Field `offset` (in doubles) of the 4-double records `base[index[k]]`, k < kLanes.
[[gnu::always_inline]] inline LaneReal gather_records(const double* base, const std::uint32_t* index, int offset) {
#if defined(__AVX512F__)
  if constexpr (kLanes == 8) {
    const __m256i records = _mm256_slli_epi32(_mm256_loadu_si256(reinterpret_cast<const __m256i*>(index)), 2);
    return LaneReal(_mm512_i32gather_pd(records, base + offset, 8));
  }
#endif
  return LaneReal([&](auto k) { return base[4 * static_cast<std::size_t>(index[k]) + offset]; });
}

/// Field `offset` (in doubles) of the consecutive records of `stride` doubles from `base`, lane k
/// reading record min(k, count − 1): a partial batch repeats its last record.
[[gnu::always_inline]] inline LaneReal gather_strided(const double* base, int stride, int count, int offset) {
#if defined(__AVX512F__)
  if constexpr (kLanes == 8) {
    const __m256i lane = _mm256_min_epi32(_mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7), _mm256_set1_epi32(count - 1));
    return LaneReal(_mm512_i32gather_pd(_mm256_mullo_epi32(lane, _mm256_set1_epi32(stride)), base + offset, 8));
  }
#endif
  return LaneReal([&](auto k) { return base[stride * std::min(static_cast<int>(k), count - 1) + offset]; });
}

#if defined(__AVX512F__)
/// Fields of eight 4-double records held as [rec0 rec1] [rec2 rec3] [rec4 rec5] [rec6 rec7]: the
/// four fields as lane vectors.
[[gnu::always_inline]] inline std::array<LaneReal, 4> transpose_records4(__m512d r0, __m512d r1, __m512d r2,
                                                                         __m512d r3) {
  const __m512i xy = _mm512_setr_epi64(0, 4, 8, 12, 1, 5, 9, 13);
  const __m512i zk = _mm512_setr_epi64(2, 6, 10, 14, 3, 7, 11, 15);
  const __m512d xy01 = _mm512_permutex2var_pd(r0, xy, r1), xy23 = _mm512_permutex2var_pd(r2, xy, r3);
  const __m512d zk01 = _mm512_permutex2var_pd(r0, zk, r1), zk23 = _mm512_permutex2var_pd(r2, zk, r3);
  return {LaneReal(_mm512_shuffle_f64x2(xy01, xy23, _MM_SHUFFLE(1, 0, 1, 0))),
          LaneReal(_mm512_shuffle_f64x2(xy01, xy23, _MM_SHUFFLE(3, 2, 3, 2))),
          LaneReal(_mm512_shuffle_f64x2(zk01, zk23, _MM_SHUFFLE(1, 0, 1, 0))),
          LaneReal(_mm512_shuffle_f64x2(zk01, zk23, _MM_SHUFFLE(3, 2, 3, 2)))};
}
/// Two 4-double records at `a` and `b` as one 8-double register [a b].
[[gnu::always_inline]] inline __m512d two_records(const double* a, const double* b) {
  return _mm512_insertf64x4(_mm512_castpd256_pd512(_mm256_loadu_pd(a)), _mm256_loadu_pd(b), 1);
}
#elif defined(__AVX2__)
/// Fields of four 4-double records r0..r3 as lane vectors (a 4 × 4 transpose).
[[gnu::always_inline]] inline std::array<LaneReal, 4> transpose_records4(__m256d r0, __m256d r1, __m256d r2,
                                                                         __m256d r3) {
  const __m256d xz01 = _mm256_unpacklo_pd(r0, r1), yk01 = _mm256_unpackhi_pd(r0, r1);  // [x0 x1 z0 z1]
  const __m256d xz23 = _mm256_unpacklo_pd(r2, r3), yk23 = _mm256_unpackhi_pd(r2, r3);
  return {LaneReal(_mm256_permute2f128_pd(xz01, xz23, 0x20)), LaneReal(_mm256_permute2f128_pd(yk01, yk23, 0x20)),
          LaneReal(_mm256_permute2f128_pd(xz01, xz23, 0x31)), LaneReal(_mm256_permute2f128_pd(yk01, yk23, 0x31))};
}
#endif

/// The four doubles from each lane's address `at[k]`, k < kLanes, as four lane vectors: one
/// 32-byte load per lane and an in-register transpose (AVX-512, AVX2) instead of a hardware gather
/// per field; lane by lane elsewhere.
[[gnu::always_inline]] inline std::array<LaneReal, 4> load_transposed4(const std::array<const double*, kLanes>& at) {
#if defined(__AVX512F__)
  if constexpr (kLanes == 8)
    return transpose_records4(two_records(at[0], at[1]), two_records(at[2], at[3]), two_records(at[4], at[5]),
                              two_records(at[6], at[7]));
#elif defined(__AVX2__)
  if constexpr (kLanes == 4)
    return transpose_records4(_mm256_loadu_pd(at[0]), _mm256_loadu_pd(at[1]), _mm256_loadu_pd(at[2]),
                              _mm256_loadu_pd(at[3]));
#endif
  std::array<LaneReal, 4> fields;
  for (int f = 0; f < 4; ++f) fields[f] = LaneReal([&](auto k) { return at[k][f]; });
  return fields;
}

/// The four fields of the 4-double records `base[index[k]]`, k < kLanes, as four lane vectors
/// (load_transposed4): the same doubles as gather_records.
[[gnu::always_inline]] inline std::array<LaneReal, 4> gather_records4(const double* base, const std::uint32_t* index) {
  std::array<const double*, kLanes> at;
  for (int k = 0; k < kLanes; ++k) at[k] = base + 4 * static_cast<std::size_t>(index[k]);
  return load_transposed4(at);
}

/// The four fields of `count` consecutive 4-double records from `base` as four lane vectors. A
/// full batch is read with four contiguous loads and a transpose (AVX-512, AVX2), a partial one
/// lane by lane (repeating its last record).
[[gnu::always_inline]] inline std::array<LaneReal, 4> load_records4(const double* base, int count) {
#if defined(__AVX512F__)
  if constexpr (kLanes == 8) {
    if (count == kLanes)
      return transpose_records4(_mm512_loadu_pd(base), _mm512_loadu_pd(base + 8), _mm512_loadu_pd(base + 16),
                                _mm512_loadu_pd(base + 24));
  }
#elif defined(__AVX2__)
  if constexpr (kLanes == 4) {
    if (count == kLanes)
      return transpose_records4(_mm256_loadu_pd(base), _mm256_loadu_pd(base + 4), _mm256_loadu_pd(base + 8),
                                _mm256_loadu_pd(base + 12));
  }
#endif
  return {gather_strided(base, 4, count, 0), gather_strided(base, 4, count, 1), gather_strided(base, 4, count, 2),
          gather_strided(base, 4, count, 3)};
}

#if defined(__AVX512F__)
/// Four registers of records (a plain struct: an array template would drop the vector type's attributes).
struct RecordRegisters {
  __m512d records[4];
};
/// The inverse of transpose_records4: four lane vectors as the eight records [rec0 rec1]
/// [rec2 rec3] [rec4 rec5] [rec6 rec7].
[[gnu::always_inline]] inline RecordRegisters untranspose_records4(const LaneReal& x, const LaneReal& y,
                                                                   const LaneReal& z, const LaneReal& k) {
  const __m512d vx = static_cast<__m512d>(x), vy = static_cast<__m512d>(y);
  const __m512d vz = static_cast<__m512d>(z), vk = static_cast<__m512d>(k);
  const __m512d xy_low = _mm512_shuffle_f64x2(vx, vy, _MM_SHUFFLE(1, 0, 1, 0));   // x0..3 y0..3
  const __m512d xy_high = _mm512_shuffle_f64x2(vx, vy, _MM_SHUFFLE(3, 2, 3, 2));  // x4..7 y4..7
  const __m512d zk_low = _mm512_shuffle_f64x2(vz, vk, _MM_SHUFFLE(1, 0, 1, 0));
  const __m512d zk_high = _mm512_shuffle_f64x2(vz, vk, _MM_SHUFFLE(3, 2, 3, 2));
  const __m512i first = _mm512_setr_epi64(0, 4, 8, 12, 1, 5, 9, 13);
  const __m512i second = _mm512_setr_epi64(2, 6, 10, 14, 3, 7, 11, 15);
  return {{_mm512_permutex2var_pd(xy_low, first, zk_low), _mm512_permutex2var_pd(xy_low, second, zk_low),
           _mm512_permutex2var_pd(xy_high, first, zk_high), _mm512_permutex2var_pd(xy_high, second, zk_high)}};
}
#elif defined(__AVX2__)
/// Four registers of records (a plain struct: an array template would drop the vector type's attributes).
struct RecordRegisters {
  __m256d records[4];
};
/// The inverse of transpose_records4: four lane vectors as the four records.
[[gnu::always_inline]] inline RecordRegisters untranspose_records4(const LaneReal& x, const LaneReal& y,
                                                                   const LaneReal& z, const LaneReal& k) {
  const __m256d vx = static_cast<__m256d>(x), vy = static_cast<__m256d>(y);
  const __m256d vz = static_cast<__m256d>(z), vk = static_cast<__m256d>(k);
  const __m256d xy01 = _mm256_unpacklo_pd(vx, vy), xy23 = _mm256_unpackhi_pd(vx, vy);  // [x0 y0 x2 y2], [x1 y1 x3 y3]
  const __m256d zk01 = _mm256_unpacklo_pd(vz, vk), zk23 = _mm256_unpackhi_pd(vz, vk);
  return {{_mm256_permute2f128_pd(xy01, zk01, 0x20), _mm256_permute2f128_pd(xy23, zk23, 0x20),
           _mm256_permute2f128_pd(xy01, zk01, 0x31), _mm256_permute2f128_pd(xy23, zk23, 0x31)}};
}
#endif

/// Writes a full batch of 4-double records from four lane vectors with the inverse transpose of
/// load_records4; false when the batch is partial or the target has neither AVX-512 nor AVX2 (the
/// caller then stores lane by lane).
[[gnu::always_inline]] inline bool store_records4([[maybe_unused]] double* base, [[maybe_unused]] int count,
                                                  [[maybe_unused]] const LaneReal& x,
                                                  [[maybe_unused]] const LaneReal& y,
                                                  [[maybe_unused]] const LaneReal& z,
                                                  [[maybe_unused]] const LaneReal& k) {
#if defined(__AVX512F__)
  if constexpr (kLanes == 8) {
    if (count == kLanes) {
      const RecordRegisters out = untranspose_records4(x, y, z, k);
      for (int r = 0; r < 4; ++r) _mm512_storeu_pd(base + 8 * r, out.records[r]);
      return true;
    }
  }
#elif defined(__AVX2__)
  if constexpr (kLanes == 4) {
    if (count == kLanes) {
      const RecordRegisters out = untranspose_records4(x, y, z, k);
      for (int r = 0; r < 4; ++r) _mm256_storeu_pd(base + 4 * r, out.records[r]);
      return true;
    }
  }
#endif
  return false;
}

/// Writes lane k of the four lane vectors to the four doubles at `at[k]`, k < kLanes: the inverse
/// of load_transposed4 (one 32-byte store per lane with AVX-512 or AVX2, lane by lane elsewhere).
[[gnu::always_inline]] inline void store_transposed4(const std::array<double*, kLanes>& at, const LaneReal& x,
                                                     const LaneReal& y, const LaneReal& z, const LaneReal& k) {
#if defined(__AVX512F__)
  if constexpr (kLanes == 8) {
    const RecordRegisters out = untranspose_records4(x, y, z, k);
    for (int r = 0; r < 4; ++r) {
      _mm256_storeu_pd(at[2 * r], _mm512_castpd512_pd256(out.records[r]));
      _mm256_storeu_pd(at[2 * r + 1], _mm512_extractf64x4_pd(out.records[r], 1));
    }
    return;
  }
#elif defined(__AVX2__)
  if constexpr (kLanes == 4) {
    const RecordRegisters out = untranspose_records4(x, y, z, k);
    for (int r = 0; r < 4; ++r) _mm256_storeu_pd(at[r], out.records[r]);
    return;
  }
#endif
  for (int lane = 0; lane < kLanes; ++lane) {
    at[lane][0] = x[lane];
    at[lane][1] = y[lane];
    at[lane][2] = z[lane];
    at[lane][3] = k[lane];
  }
}

/// A full batch of 3-double records (kLanes × 3 contiguous doubles from `base`) as three lane
/// vectors: three loads and permutes with AVX-512, lane by lane elsewhere.
[[gnu::always_inline]] inline std::array<LaneReal, 3> load_records3(const double* base) {
#if defined(__AVX512F__)
  if constexpr (kLanes == 8) {
    // [x0 y0 z0 x1 y1 z1 x2 y2] [z2 x3 y3 z3 x4 y4 z4 x5] [y5 z5 x6 y6 z6 x7 y7 z7]
    const __m512d m0 = _mm512_loadu_pd(base), m1 = _mm512_loadu_pd(base + 8), m2 = _mm512_loadu_pd(base + 16);
    const auto field = [&](__m512i from01, __m512i with2) {
      return LaneReal(_mm512_permutex2var_pd(_mm512_permutex2var_pd(m0, from01, m1), with2, m2));
    };
    return {field(_mm512_setr_epi64(0, 3, 6, 9, 12, 15, 0, 0), _mm512_setr_epi64(0, 1, 2, 3, 4, 5, 10, 13)),
            field(_mm512_setr_epi64(1, 4, 7, 10, 13, 0, 0, 0), _mm512_setr_epi64(0, 1, 2, 3, 4, 8, 11, 14)),
            field(_mm512_setr_epi64(2, 5, 8, 11, 14, 0, 0, 0), _mm512_setr_epi64(0, 1, 2, 3, 4, 9, 12, 15))};
  }
#endif
  return {gather_strided(base, 3, kLanes, 0), gather_strided(base, 3, kLanes, 1), gather_strided(base, 3, kLanes, 2)};
}

/// Writes a full batch of 3-double records (8 × 3 contiguous doubles) from three lane vectors;
/// false when the batch is partial or the target has no AVX-512.
[[gnu::always_inline]] inline bool store_records3([[maybe_unused]] double* base, [[maybe_unused]] int count,
                                                  [[maybe_unused]] const LaneReal& x,
                                                  [[maybe_unused]] const LaneReal& y,
                                                  [[maybe_unused]] const LaneReal& z) {
#if defined(__AVX512F__)
  if constexpr (kLanes == 8) {
    if (count == kLanes) {
      const __m512d vx = static_cast<__m512d>(x), vy = static_cast<__m512d>(y), vz = static_cast<__m512d>(z);
      // [x0 y0 z0 x1 y1 z1 x2 y2] [z2 x3 y3 z3 x4 y4 z4 x5] [y5 z5 x6 y6 z6 x7 y7 z7]
      const __m512d xy0 = _mm512_permutex2var_pd(vx, _mm512_setr_epi64(0, 8, 0, 1, 9, 0, 2, 10), vy);
      const __m512d xy1 = _mm512_permutex2var_pd(vx, _mm512_setr_epi64(0, 3, 11, 0, 4, 12, 0, 5), vy);
      const __m512d xy2 = _mm512_permutex2var_pd(vx, _mm512_setr_epi64(13, 0, 6, 14, 0, 7, 15, 0), vy);
      _mm512_storeu_pd(base, _mm512_permutex2var_pd(xy0, _mm512_setr_epi64(0, 1, 8, 3, 4, 9, 6, 7), vz));
      _mm512_storeu_pd(base + 8, _mm512_permutex2var_pd(xy1, _mm512_setr_epi64(10, 1, 2, 11, 4, 5, 12, 7), vz));
      _mm512_storeu_pd(base + 16, _mm512_permutex2var_pd(xy2, _mm512_setr_epi64(0, 13, 2, 3, 14, 5, 6, 15), vz));
      return true;
    }
  }
#endif
  return false;
}

/// +1 for the gather entries (2p) that add their pair's force and −1 for those (2p + 1) that
/// subtract it, of the kLanes entries from `entries`.
[[gnu::always_inline]] inline LaneReal entry_signs(const std::uint32_t* entries) {
#if defined(__AVX512F__)
  if constexpr (kLanes == 8) {
    const __m256i odd =
        _mm256_and_si256(_mm256_loadu_si256(reinterpret_cast<const __m256i*>(entries)), _mm256_set1_epi32(1));
    return LaneReal(_mm512_cvtepi32_pd(_mm256_sub_epi32(_mm256_set1_epi32(1), _mm256_slli_epi32(odd, 1))));
  }
#endif
  return LaneReal([&](auto k) { return (entries[k] & 1) != 0 ? -1.0 : 1.0; });
}

/// Writes lane k of each of `fields` to field f of the k-th consecutive record of `stride` doubles
/// from `base`, for the lanes k < count. A full batch runs a loop of constant trip count (unrolled,
/// no per-lane branch).
template <std::size_t Fields>
[[gnu::always_inline]] inline void store_strided(double* base, int stride, int count,
                                                 const std::array<LaneReal, Fields>& fields) {
  alignas(64) double out[Fields][kLanes];
  for (std::size_t f = 0; f < Fields; ++f) fields[f].copy_to(out[f], stdx::vector_aligned);
  const auto write = [&](int lane) {
    for (std::size_t f = 0; f < Fields; ++f) base[stride * lane + static_cast<int>(f)] = out[f][lane];
  };
  if (count == kLanes) {
    for (int lane = 0; lane < kLanes; ++lane) write(lane);
  } else {
    for (int lane = 0; lane < count; ++lane) write(lane);
  }
}

}  // namespace triax
