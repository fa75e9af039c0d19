// posegraft/runtime/search.hpp -- exact weighted nearest-neighbour search over the
// feature rows of a PoseDatabase: the search policies of ReplacementSolver.
//
// Eq. 1 (see replacement_solver.hpp) is, per query, a weighted squared Euclidean
// distance between the query's target row t and a sample's row x:
//     cost(x) = sum_d w_d (t_d - x_d)^2,     w_d >= 0 per query.
// A search policy P is any type with
//     explicit P(const PoseDatabase&);                  // setup: builds its index
//     void search(const SearchQuery&, TopK&) const noexcept;
//     const char* name() const noexcept;
//     std::size_t memory_bytes() const noexcept;        // index bytes beyond the database
// and optionally a per-caller scratch type, which ReplacementSolver then owns:
//     struct Scratch { explicit Scratch(const P&); };   // setup: may allocate
//     void search(const SearchQuery&, TopK&, Scratch&) const noexcept;
// search() fills the k best samples in ascending (cost, sample index) order. A policy
// may honour SearchQuery::work_limit (an anytime search: stop early, TopK::complete =
// false); one that ignores it answers exactly and leaves complete = true.
//
// Policies here:
//   BruteForceSearch  the reference: every row, no pruning.
//   BoxTreeSearch     (the default) exact: axis-aligned bounding boxes over runs of 8
//                     consecutive frames (leaves; 4 from 500,000 samples), grouped by a
//                     tree of median splits on far-pair directions, flattened to 8 (16)
//                     children per node whose boxes are contiguous; boxes stored as
//                     byte codes (288 B instead of 1,152 B) with an integer kernel and,
//                     with leaves of 8, a byte code of every row whose bound is checked
//                     before the float distance; warm-start
//                     hints evaluated first, then depth-first with the nearest child
//                     first, or best-first at a cold start (no hint); early exit inside
//                     every distance and bound once it exceeds the current k-th best cost.
//   RunBoxSearch      exact: Motion Matching's two levels of boxes over runs of
//                     consecutive samples (16 and 128), scanned linearly; kept as the
//                     measured alternative (docs/benchmarks.md).
//
// Exactness. A node is pruned only when its bound is strictly greater than the
// current k-th best cost, ties between samples are broken by the smaller sample index,
// and every bound is <= the distance the brute force computes for every row below it
// (as computed, in float), so the results equal the brute force's exactly, ties
// included. Why the bounds are below the distances:
// * Float boxes (BoxCodes::float32): a box lower bound and a row distance are computed
//   by the same lane structure (16 float lanes, the same summation order, see
//   detail::hsum16), and the box gap of every dimension is <= |t_d - x_d| for every row
//   inside the box, so with IEEE rounding (monotone) the bound is <= the distance, bit
//   for bit.
// * Coded boxes and byte rows (uint16, uint8): the codes are rounded outwards, so in
//   REAL arithmetic the coded box contains the float box and its bound B (from the
//   query rounded outwards too, t' up and down, integer gaps of uint8 rounded down,
//   weights rounded down) is <= the real distance D of every row inside. The float
//   computations differ from the real ones only by relative roundings: every term is
//   >= 0, so the computed sum of <= 160 terms (<= 36 16-lane blocks) has relative error
//   <= ~200 u (u = 2^-24) = 1.2e-5 for the distance, and the uint8 bound is an exact
//   integer sum times one rounded scale. The bound's scale (uint8) or weights (uint16)
//   are shrunk by 2^-12 = 2.4e-4, far more than both errors: computed bound <
//   (1 - 2^-13) B <= (1 - 2^-13) D < computed distance whenever D > 0. So the coded bounds
//   are strictly below the brute force's distances (tested directly per sample:
//   BoxTreeSearch::sample_bounds).
//
// Thread safety: a constructed policy is immutable; search() is const, allocates
// nothing and may run concurrently from any number of threads (each with its own
// SearchQuery, TopK and Scratch). The policy keeps a pointer to the PoseDatabase, which must
// outlive it and not change.
#pragma once

#include "posegraft/config.hpp"
#include "posegraft/setup/pose_database.hpp"

#include <algorithm>
#include <cmath>
#include <array>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <numeric>
#include <type_traits>
#include <utility>
#include <vector>

#if defined(__SSE2__) || defined(_M_X64)
#include <emmintrin.h>
#endif
#if (defined(__GNUC__) || defined(__clang__)) && (defined(__x86_64__) || defined(__i386__)) && !defined(POSEGRAFT_NO_AVX2_DISPATCH)
#include <immintrin.h>
#endif

namespace posegraft {

/// Largest top-k a query may ask for.
inline constexpr int kMaxTopK = 8;

/// Work counters of one search (benchmarks); optional.
struct SearchStats {
  long long rows = 0;   ///< row distances computed (hints included)
  long long boxes = 0;  ///< box lower bounds computed
  long long row_bounds = 0;  ///< byte-row lower bounds computed (BoxTreeSearch::Options::byte_rows)
};

/// One prepared Eq. 1 query in the database's row layout.
struct SearchQuery {
  const float* target = nullptr;  ///< feature_stride() floats
  const float* weight = nullptr;  ///< feature_stride() floats, each >= 0 (0 in the padding)
  int top_k = 1;                  ///< 1..kMaxTopK
  const int* hints = nullptr;     ///< samples to evaluate first (warm start); any valid indices
  int hint_count = 0;
  SearchStats* stats = nullptr;   ///< when set, counters are added to it
  /// Work limit (anytime search): after this many bounds and distances (hints
  /// included), and once it holds top_k samples, a policy that supports it stops with
  /// the best samples found so far and sets TopK::complete = false. The traversal
  /// order does not depend on the limit's value, so more work never gives a worse
  /// answer (BoxTreeSearch: best-first under a limit from kLargeDatabase samples).
  /// 0 = no limit: the exact answer. BoxTreeSearch and BruteForceSearch support it.
  long long work_limit = 0;
};

/// The k best (cost, sample) pairs so far, ascending; ties by smaller sample index.
struct TopK {
  int k = 1;
  int count = 0;
  std::array<float, kMaxTopK> cost{};
  std::array<int, kMaxTopK> sample{};
  /// false when the search stopped at SearchQuery::work_limit before proving that
  /// these are the k best (they are then the best of the samples it looked at).
  bool complete = true;

  void reset(int k_) noexcept {
    k = k_ < 1 ? 1 : (k_ > kMaxTopK ? kMaxTopK : k_);
    count = 0;
    complete = true;
  }
  /// Costs strictly greater than this cannot enter.
  float bound() const noexcept { return count < k ? std::numeric_limits<float>::infinity() : cost[static_cast<std::size_t>(k - 1)]; }
  void offer(float c, int s) noexcept {
    if (count == k) {
      const float worst = cost[static_cast<std::size_t>(k - 1)];
      if (c > worst || (c == worst && s >= sample[static_cast<std::size_t>(k - 1)])) return;
    }
    for (int i = 0; i < count; ++i)
      if (sample[static_cast<std::size_t>(i)] == s) return;  // a hint seen again
    int i = count < k ? count++ : k - 1;
    while (i > 0) {
      const auto p = static_cast<std::size_t>(i - 1);
      if (cost[p] < c || (cost[p] == c && sample[p] < s)) break;
      cost[p + 1] = cost[p];
      sample[p + 1] = sample[p];
      --i;
    }
    cost[static_cast<std::size_t>(i)] = c;
    sample[static_cast<std::size_t>(i)] = s;
  }
};

namespace detail {

/// Floats between early-exit checks in the kernels (a multiple of 16).
inline constexpr int kExitCheckFloats = 48;

// Kernel structure, shared by every implementation so that results are bit-identical
// whichever runs: 16 float lanes, lane i accumulating the dimensions d = i (mod 16)
// in increasing d, each step lane += (w_d * e_d) * e_d with e_d = x_d - t_d (no fused
// multiply-add); the sum of the lanes is s_i = lane_i + lane_{i+8} (i < 8), then
// ((s0 + s4) + (s1 + s5)) + ((s2 + s6) + (s3 + s7)). The stride is a multiple of 8;
// a last half block of 8 feeds lanes 0..7.
inline float hsum16(const float a[16]) noexcept {
  float s[8];
  for (int i = 0; i < 8; ++i) s[i] = a[i] + a[i + 8];
  return ((s[0] + s[4]) + (s[1] + s[5])) + ((s[2] + s[6]) + (s[3] + s[7]));
}

#if defined(__SSE2__) || defined(_M_X64)
// Baseline x86-64 kernels (SSE2): four registers hold lanes 0-3, 4-7, 8-11, 12-15.
inline float hsum16_sse(__m128 r0, __m128 r1, __m128 r2, __m128 r3) noexcept {
  alignas(16) float s[8];
  _mm_store_ps(s, _mm_add_ps(r0, r2));
  _mm_store_ps(s + 4, _mm_add_ps(r1, r3));
  return ((s[0] + s[4]) + (s[1] + s[5])) + ((s[2] + s[6]) + (s[3] + s[7]));
}
inline __m128 distance_step_sse(__m128 acc, const float* x, const float* t, const float* w) noexcept {
  const __m128 e = _mm_sub_ps(_mm_loadu_ps(x), _mm_loadu_ps(t));
  return _mm_add_ps(acc, _mm_mul_ps(_mm_mul_ps(_mm_loadu_ps(w), e), e));
}
inline __m128 box_step_sse(__m128 acc, const float* lo, const float* hi, const float* t, const float* w) noexcept {
  const __m128 tt = _mm_loadu_ps(t);
  const __m128 e = _mm_max_ps(_mm_max_ps(_mm_sub_ps(_mm_loadu_ps(lo), tt), _mm_sub_ps(tt, _mm_loadu_ps(hi))), _mm_setzero_ps());
  return _mm_add_ps(acc, _mm_mul_ps(_mm_mul_ps(_mm_loadu_ps(w), e), e));
}
inline float weighted_distance_generic(const float* x, const float* t, const float* w, int stride, float bound) noexcept {
  __m128 r0 = _mm_setzero_ps(), r1 = r0, r2 = r0, r3 = r0;
  int d = 0;
  for (; d + 16 <= stride; d += 16) {
    r0 = distance_step_sse(r0, x + d, t + d, w + d);
    r1 = distance_step_sse(r1, x + d + 4, t + d + 4, w + d + 4);
    r2 = distance_step_sse(r2, x + d + 8, t + d + 8, w + d + 8);
    r3 = distance_step_sse(r3, x + d + 12, t + d + 12, w + d + 12);
    if ((d + 16) % kExitCheckFloats == 0 && d + 16 < stride) {
      const float partial = hsum16_sse(r0, r1, r2, r3);
      if (partial > bound) return partial;
    }
  }
  if (d < stride) {
    r0 = distance_step_sse(r0, x + d, t + d, w + d);
    r1 = distance_step_sse(r1, x + d + 4, t + d + 4, w + d + 4);
  }
  return hsum16_sse(r0, r1, r2, r3);
}
inline float box_lower_bound_generic(const float* box, const float* t, const float* w, int stride, float bound) noexcept {
  __m128 r0 = _mm_setzero_ps(), r1 = r0, r2 = r0, r3 = r0;
  int d = 0;
  for (; d + 16 <= stride; d += 16) {
    const float* lo = box + 2 * d;
    const float* hi = lo + 16;
    r0 = box_step_sse(r0, lo, hi, t + d, w + d);
    r1 = box_step_sse(r1, lo + 4, hi + 4, t + d + 4, w + d + 4);
    r2 = box_step_sse(r2, lo + 8, hi + 8, t + d + 8, w + d + 8);
    r3 = box_step_sse(r3, lo + 12, hi + 12, t + d + 12, w + d + 12);
    if ((d + 16) % kExitCheckFloats == 0 && d + 16 < stride) {
      const float partial = hsum16_sse(r0, r1, r2, r3);
      if (partial > bound) return partial;
    }
  }
  if (d < stride) {
    const float* lo = box + 2 * d;
    r0 = box_step_sse(r0, lo, lo + 16, t + d, w + d);
    r1 = box_step_sse(r1, lo + 4, lo + 20, t + d + 4, w + d + 4);
  }
  return hsum16_sse(r0, r1, r2, r3);
}
#else
/// Portable kernels (any compiler).
inline float weighted_distance_generic(const float* x, const float* t, const float* w, int stride, float bound) noexcept {
  float acc[16] = {};
  int d = 0;
  for (; d + 16 <= stride; d += 16) {
    for (int i = 0; i < 16; ++i) {
      const float e = x[d + i] - t[d + i];
      acc[i] += (w[d + i] * e) * e;
    }
    if ((d + 16) % kExitCheckFloats == 0 && d + 16 < stride) {
      const float partial = hsum16(acc);
      if (partial > bound) return partial;
    }
  }
  if (d < stride) {
    for (int i = 0; i < 8; ++i) {
      const float e = x[d + i] - t[d + i];
      acc[i] += (w[d + i] * e) * e;
    }
  }
  return hsum16(acc);
}

inline float box_lower_bound_generic(const float* box, const float* t, const float* w, int stride, float bound) noexcept {
  float acc[16] = {};
  int d = 0;
  for (; d + 16 <= stride; d += 16) {
    const float* lo = box + 2 * d;
    const float* hi = lo + 16;
    for (int i = 0; i < 16; ++i) {
      const float e = std::max(std::max(lo[i] - t[d + i], t[d + i] - hi[i]), 0.f);
      acc[i] += (w[d + i] * e) * e;
    }
    if ((d + 16) % kExitCheckFloats == 0 && d + 16 < stride) {
      const float partial = hsum16(acc);
      if (partial > bound) return partial;
    }
  }
  if (d < stride) {
    const float* lo = box + 2 * d;
    const float* hi = lo + 16;
    for (int i = 0; i < 8; ++i) {
      const float e = std::max(std::max(lo[i] - t[d + i], t[d + i] - hi[i]), 0.f);
      acc[i] += (w[d + i] * e) * e;
    }
  }
  return hsum16(acc);
}
#endif

#if (defined(__GNUC__) || defined(__clang__)) && (defined(__x86_64__) || defined(__i386__)) && !defined(POSEGRAFT_NO_AVX2_DISPATCH)
#define POSEGRAFT_AVX2_DISPATCH 1
// AVX2 versions, compiled for AVX2 whatever the translation unit's flags and chosen
// at run time (CPUID): same lane structure as above, so the same bits.
__attribute__((target("avx2"))) inline float hsum16_avx2(__m256 a0, __m256 a1) noexcept {
  alignas(32) float s[8];
  _mm256_store_ps(s, _mm256_add_ps(a0, a1));
  return ((s[0] + s[4]) + (s[1] + s[5])) + ((s[2] + s[6]) + (s[3] + s[7]));
}

__attribute__((target("avx2"))) inline __m256 distance_step_avx2(__m256 acc, const float* x, const float* t, const float* w) noexcept {
  const __m256 e = _mm256_sub_ps(_mm256_loadu_ps(x), _mm256_loadu_ps(t));
  return _mm256_add_ps(acc, _mm256_mul_ps(_mm256_mul_ps(_mm256_loadu_ps(w), e), e));
}

__attribute__((target("avx2"))) inline __m256 box_step_avx2(__m256 acc, const float* lo, const float* hi, const float* t,
                                                            const float* w) noexcept {
  const __m256 tt = _mm256_loadu_ps(t);
  const __m256 e = _mm256_max_ps(_mm256_max_ps(_mm256_sub_ps(_mm256_loadu_ps(lo), tt), _mm256_sub_ps(tt, _mm256_loadu_ps(hi))),
                                 _mm256_setzero_ps());
  return _mm256_add_ps(acc, _mm256_mul_ps(_mm256_mul_ps(_mm256_loadu_ps(w), e), e));
}

__attribute__((target("avx2"))) inline float weighted_distance_avx2(const float* x, const float* t, const float* w, int stride,
                                                                     float bound) noexcept {
  __m256 a0 = _mm256_setzero_ps(), a1 = _mm256_setzero_ps();
  int d = 0;
  for (; d + 16 <= stride; d += 16) {
    a0 = distance_step_avx2(a0, x + d, t + d, w + d);
    a1 = distance_step_avx2(a1, x + d + 8, t + d + 8, w + d + 8);
    if ((d + 16) % kExitCheckFloats == 0 && d + 16 < stride) {
      const float partial = hsum16_avx2(a0, a1);
      if (partial > bound) return partial;
    }
  }
  if (d < stride) a0 = distance_step_avx2(a0, x + d, t + d, w + d);
  return hsum16_avx2(a0, a1);
}

__attribute__((target("avx2"))) inline float box_lower_bound_avx2(const float* box, const float* t, const float* w, int stride,
                                                                   float bound) noexcept {
  __m256 a0 = _mm256_setzero_ps(), a1 = _mm256_setzero_ps();
  int d = 0;
  for (; d + 16 <= stride; d += 16) {
    const float* lo = box + 2 * d;
    a0 = box_step_avx2(a0, lo, lo + 16, t + d, w + d);
    a1 = box_step_avx2(a1, lo + 8, lo + 24, t + d + 8, w + d + 8);
    if ((d + 16) % kExitCheckFloats == 0 && d + 16 < stride) {
      const float partial = hsum16_avx2(a0, a1);
      if (partial > bound) return partial;
    }
  }
  if (d < stride) a0 = box_step_avx2(a0, box + 2 * d, box + 2 * d + 16, t + d, w + d);
  return hsum16_avx2(a0, a1);
}

inline bool cpu_has_avx2() noexcept {
  static const bool yes = [] {
    __builtin_cpu_init();
    return __builtin_cpu_supports("avx2") != 0;
  }();
  return yes;
}
#endif

/// sum_d w_d (x_d - t_d)^2 over `stride` floats (a multiple of 8). Returns early a
/// partial sum (> bound) as soon as one exceeds `bound`.
inline float weighted_distance(const float* x, const float* t, const float* w, int stride, float bound) noexcept {
#ifdef POSEGRAFT_AVX2_DISPATCH
  if (cpu_has_avx2()) return weighted_distance_avx2(x, t, w, stride, bound);
#endif
  return weighted_distance_generic(x, t, w, stride, bound);
}

/// Floats of one box for rows of `stride` floats (see box_lower_bound).
inline int box_floats(int stride) noexcept { return 2 * ((stride + 15) / 16 * 16); }

/// Lower bound of weighted_distance over every row inside a box; same lane
/// structure, so it never exceeds the distance of a row in the box. Box layout:
/// per block of 16 dimensions, 16 lower bounds then 16 upper bounds (box_floats()
/// floats in all), so that an early exit reads one contiguous prefix.
inline float box_lower_bound(const float* box, const float* t, const float* w, int stride, float bound) noexcept {
#ifdef POSEGRAFT_AVX2_DISPATCH
  if (cpu_has_avx2()) return box_lower_bound_avx2(box, t, w, stride, bound);
#endif
  return box_lower_bound_generic(box, t, w, stride, bound);
}

// ---- Quantized boxes (BoxTreeSearch::BoxCodes) ----
// A box stored as integer codes c in [0, L] (L = 255 for uint8, 65535 for uint16) of a
// per-dimension frame: the code c stands for base_d + c * step_d (real arithmetic),
// with the lower corner rounded down and the upper corner rounded up at build time,
// so the coded box contains the float box. The query is moved into code units once
// per search (CodeQuery): t_d' = (t_d - base_d) / step_d, rounded up (t_up) and down
// (t_dn) to floats, and w_d' = w_d step_d^2 shrunk by a safety margin (see
// BoxTreeSearch's exactness note). Layout per block of 16 dimensions: 16 lower codes
// then 16 upper codes, as the float boxes; same lane structure as the float kernels.

/// Largest feature stride (kMaxJoints joints of 9 floats, padded to 16).
inline constexpr int kMaxFeatureStride = (9 * kMaxJoints + 15) / 16 * 16;

/// A query in code units (built on the stack by each search; no allocation).
struct CodeQuery {
  alignas(32) float t_up[kMaxFeatureStride];
  alignas(32) float t_dn[kMaxFeatureStride];
  alignas(32) float w[kMaxFeatureStride];
};

/// Codes of one box for rows of `stride` floats.
inline int box_codes(int stride) noexcept { return 2 * ((stride + 15) / 16 * 16); }

template <class Code>
inline float code_box_lower_bound_portable(const Code* box, const CodeQuery& q, int stride, float bound) noexcept {
  float acc[16] = {};
  int d = 0;
  for (; d + 16 <= stride; d += 16) {
    const Code* lo = box + 2 * d;
    const Code* hi = lo + 16;
    for (int i = 0; i < 16; ++i) {
      const float e = std::max(std::max(static_cast<float>(lo[i]) - q.t_up[d + i], q.t_dn[d + i] - static_cast<float>(hi[i])), 0.f);
      acc[i] += (q.w[d + i] * e) * e;
    }
    if ((d + 16) % kExitCheckFloats == 0 && d + 16 < stride) {
      const float partial = hsum16(acc);
      if (partial > bound) return partial;
    }
  }
  if (d < stride) {
    const Code* lo = box + 2 * d;
    const Code* hi = lo + 16;
    for (int i = 0; i < 8; ++i) {
      const float e = std::max(std::max(static_cast<float>(lo[i]) - q.t_up[d + i], q.t_dn[d + i] - static_cast<float>(hi[i])), 0.f);
      acc[i] += (q.w[d + i] * e) * e;
    }
  }
  return hsum16(acc);
}

#if defined(__SSE2__) || defined(_M_X64)
// 16 codes as four float vectors (lanes 0-3, 4-7, 8-11, 12-15).
inline void load_codes_sse(const std::uint8_t* c, __m128 out[4]) noexcept {
  const __m128i z = _mm_setzero_si128();
  const __m128i x = _mm_loadu_si128(reinterpret_cast<const __m128i*>(c));
  const __m128i a = _mm_unpacklo_epi8(x, z), b = _mm_unpackhi_epi8(x, z);
  out[0] = _mm_cvtepi32_ps(_mm_unpacklo_epi16(a, z));
  out[1] = _mm_cvtepi32_ps(_mm_unpackhi_epi16(a, z));
  out[2] = _mm_cvtepi32_ps(_mm_unpacklo_epi16(b, z));
  out[3] = _mm_cvtepi32_ps(_mm_unpackhi_epi16(b, z));
}
inline void load_codes_sse(const std::uint16_t* c, __m128 out[4]) noexcept {
  const __m128i z = _mm_setzero_si128();
  const __m128i a = _mm_loadu_si128(reinterpret_cast<const __m128i*>(c));
  const __m128i b = _mm_loadu_si128(reinterpret_cast<const __m128i*>(c + 8));
  out[0] = _mm_cvtepi32_ps(_mm_unpacklo_epi16(a, z));
  out[1] = _mm_cvtepi32_ps(_mm_unpackhi_epi16(a, z));
  out[2] = _mm_cvtepi32_ps(_mm_unpacklo_epi16(b, z));
  out[3] = _mm_cvtepi32_ps(_mm_unpackhi_epi16(b, z));
}
inline __m128 code_box_step_sse(__m128 acc, __m128 lo, __m128 hi, const float* t_up, const float* t_dn, const float* w) noexcept {
  const __m128 e = _mm_max_ps(_mm_max_ps(_mm_sub_ps(lo, _mm_loadu_ps(t_up)), _mm_sub_ps(_mm_loadu_ps(t_dn), hi)), _mm_setzero_ps());
  return _mm_add_ps(acc, _mm_mul_ps(_mm_mul_ps(_mm_loadu_ps(w), e), e));
}
template <class Code>
inline float code_box_lower_bound_generic(const Code* box, const CodeQuery& q, int stride, float bound) noexcept {
  __m128 r[4] = {_mm_setzero_ps(), _mm_setzero_ps(), _mm_setzero_ps(), _mm_setzero_ps()};
  __m128 lo[4], hi[4];
  int d = 0;
  for (; d + 16 <= stride; d += 16) {
    load_codes_sse(box + 2 * d, lo);
    load_codes_sse(box + 2 * d + 16, hi);
    for (int i = 0; i < 4; ++i) r[i] = code_box_step_sse(r[i], lo[i], hi[i], q.t_up + d + 4 * i, q.t_dn + d + 4 * i, q.w + d + 4 * i);
    if ((d + 16) % kExitCheckFloats == 0 && d + 16 < stride) {
      const float partial = hsum16_sse(r[0], r[1], r[2], r[3]);
      if (partial > bound) return partial;
    }
  }
  if (d < stride) {  // the block's 16 code slots exist (zero padding); lanes 0..7 used
    load_codes_sse(box + 2 * d, lo);
    load_codes_sse(box + 2 * d + 16, hi);
    for (int i = 0; i < 2; ++i) r[i] = code_box_step_sse(r[i], lo[i], hi[i], q.t_up + d + 4 * i, q.t_dn + d + 4 * i, q.w + d + 4 * i);
  }
  return hsum16_sse(r[0], r[1], r[2], r[3]);
}
#else
template <class Code>
inline float code_box_lower_bound_generic(const Code* box, const CodeQuery& q, int stride, float bound) noexcept {
  return code_box_lower_bound_portable(box, q, stride, bound);
}
#endif

#ifdef POSEGRAFT_AVX2_DISPATCH
__attribute__((target("avx2"))) inline __m256 load_codes_avx2(const std::uint8_t* c) noexcept {
  return _mm256_cvtepi32_ps(_mm256_cvtepu8_epi32(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(c))));
}
__attribute__((target("avx2"))) inline __m256 load_codes_avx2(const std::uint16_t* c) noexcept {
  return _mm256_cvtepi32_ps(_mm256_cvtepu16_epi32(_mm_loadu_si128(reinterpret_cast<const __m128i*>(c))));
}
template <class Code>
__attribute__((target("avx2"))) inline __m256 code_box_step_avx2(__m256 acc, const Code* lo, const Code* hi, const float* t_up,
                                                                 const float* t_dn, const float* w) noexcept {
  const __m256 e = _mm256_max_ps(_mm256_max_ps(_mm256_sub_ps(load_codes_avx2(lo), _mm256_load_ps(t_up)),
                                               _mm256_sub_ps(_mm256_load_ps(t_dn), load_codes_avx2(hi))),
                                 _mm256_setzero_ps());
  return _mm256_add_ps(acc, _mm256_mul_ps(_mm256_mul_ps(_mm256_load_ps(w), e), e));
}
template <class Code>
__attribute__((target("avx2"))) inline float code_box_lower_bound_avx2(const Code* box, const CodeQuery& q, int stride,
                                                                        float bound) noexcept {
  __m256 a0 = _mm256_setzero_ps(), a1 = _mm256_setzero_ps();
  int d = 0;
  for (; d + 16 <= stride; d += 16) {
    const Code* lo = box + 2 * d;
    a0 = code_box_step_avx2(a0, lo, lo + 16, q.t_up + d, q.t_dn + d, q.w + d);
    a1 = code_box_step_avx2(a1, lo + 8, lo + 24, q.t_up + d + 8, q.t_dn + d + 8, q.w + d + 8);
    if ((d + 16) % kExitCheckFloats == 0 && d + 16 < stride) {
      const float partial = hsum16_avx2(a0, a1);
      if (partial > bound) return partial;
    }
  }
  if (d < stride) a0 = code_box_step_avx2(a0, box + 2 * d, box + 2 * d + 16, q.t_up + d, q.t_dn + d, q.w + d);
  return hsum16_avx2(a0, a1);
}
#endif

/// Lower bound (in the margin sense of BoxTreeSearch's exactness note) of the weighted
/// distance of every row inside a coded box; early exit as box_lower_bound.
template <class Code>
inline float code_box_lower_bound(const Code* box, const CodeQuery& q, int stride, float bound) noexcept {
#ifdef POSEGRAFT_AVX2_DISPATCH
  if (cpu_has_avx2()) return code_box_lower_bound_avx2(box, q, stride, bound);
#endif
  return code_box_lower_bound_generic(box, q, stride, bound);
}

// ---- Byte boxes (BoxCodes::uint8): an integer kernel ----
// Codes c in [0, 255] of the same frame. The query becomes integers too: ceil(t') and
// floor(t') clamped to [0, 255], so that in each dimension the gap in codes
//     g = max(c_lo - ceil(t'), floor(t') - c_hi, 0)   (saturating byte subtractions)
// is an integer <= the real gap max(c_lo - t', t' - c_hi, 0) (at most one of the two
// terms is positive since c_lo <= c_hi); g is capped at 181 (181^2 < 2^15, so that the
// squares fit the signed 16-bit multiply-add, a smaller g stays a lower bound). The
// weights become integers wq_d = floor(w_d step_d^2 / scale) <= 2^31 / (2 * 181^2 *
// blocks), so the sum S = sum_d wq_d g_d^2 is EXACT in 32-bit integers whatever the
// order, and the bound is float(S) * scale (scale shrunk by the margin of the exactness
// note). Every implementation returns the same bits. Per 16 dimensions: two byte
// subtractions, a min, a widening, a 16-bit multiply and a multiply-add.

/// A query for byte boxes (built on the stack by each search; no allocation).
struct ByteCodeQuery {
  alignas(32) std::uint8_t t_ceil[kMaxFeatureStride];
  alignas(32) std::uint8_t t_floor[kMaxFeatureStride];
  alignas(32) std::uint8_t t_floor_1[kMaxFeatureStride];  // max(floor(t') - 1, 0), for byte rows
  alignas(32) std::int16_t w[kMaxFeatureStride];  // 0 in the padding
  float scale = 0.f;
};

inline constexpr int kByteGapCap = 181;
/// Blocks of 16 dimensions between early-exit checks of the byte kernels.
inline constexpr int kByteExitBlocks = 3;

// One kernel serves byte boxes and byte rows. Per block b of 16 dimensions it reads 16
// lower codes at lo + step * b and 16 upper codes at hi + step * b, and compares them
// with t_ceil and t_floor: a box is (lo = box, hi = box + 16, step 32, t_floor); a row
// is the box [c, c + 1] (lo = hi = row, step 16, with t_floor_1 folding in the + 1, see
// "Byte rows" below).
inline float byte_gap_bound_portable(const std::uint8_t* lo, const std::uint8_t* hi, int step, const std::uint8_t* t_floor,
                                     const ByteCodeQuery& q, int stride, float bound) noexcept {
  std::int64_t sum = 0;
  const int blocks = (stride + 15) / 16;
  for (int b = 0; b < blocks; ++b) {
    const std::uint8_t* l = lo + step * b;
    const std::uint8_t* h = hi + step * b;
    for (int i = 0; i < 16; ++i) {
      const int d = 16 * b + i;
      const int g = std::min(kByteGapCap, std::max({int{l[i]} - int{q.t_ceil[d]}, int{t_floor[d]} - int{h[i]}, 0}));
      sum += std::int64_t{q.w[d]} * g * g;
    }
    if ((b + 1) % kByteExitBlocks == 0 && 16 * (b + 1) < stride) {
      const float partial = static_cast<float>(sum) * q.scale;
      if (partial > bound) return partial;
    }
  }
  return static_cast<float>(sum) * q.scale;
}

#if defined(__SSE2__) || defined(_M_X64)
inline int hsum_epi32_sse(__m128i s) noexcept {
  s = _mm_add_epi32(s, _mm_shuffle_epi32(s, 0x4E));
  s = _mm_add_epi32(s, _mm_shuffle_epi32(s, 0xB1));
  return _mm_cvtsi128_si32(s);
}
inline float byte_gap_bound_generic(const std::uint8_t* lo, const std::uint8_t* hi, int step, const std::uint8_t* t_floor,
                                    const ByteCodeQuery& q, int stride, float bound) noexcept {
  const __m128i z = _mm_setzero_si128();
  const __m128i cap = _mm_set1_epi8(static_cast<char>(kByteGapCap));
  __m128i acc = z;
  const int blocks = (stride + 15) / 16;
  for (int b = 0; b < blocks; ++b) {
    const __m128i l = _mm_loadu_si128(reinterpret_cast<const __m128i*>(lo + step * b));
    const __m128i h = _mm_loadu_si128(reinterpret_cast<const __m128i*>(hi + step * b));
    const __m128i tc = _mm_load_si128(reinterpret_cast<const __m128i*>(q.t_ceil + 16 * b));
    const __m128i tf = _mm_load_si128(reinterpret_cast<const __m128i*>(t_floor + 16 * b));
    const __m128i g = _mm_min_epu8(_mm_or_si128(_mm_subs_epu8(l, tc), _mm_subs_epu8(tf, h)), cap);
    const __m128i g0 = _mm_unpacklo_epi8(g, z), g1 = _mm_unpackhi_epi8(g, z);
    const __m128i w0 = _mm_load_si128(reinterpret_cast<const __m128i*>(q.w + 16 * b));
    const __m128i w1 = _mm_load_si128(reinterpret_cast<const __m128i*>(q.w + 16 * b + 8));
    acc = _mm_add_epi32(acc, _mm_madd_epi16(_mm_mullo_epi16(g0, g0), w0));
    acc = _mm_add_epi32(acc, _mm_madd_epi16(_mm_mullo_epi16(g1, g1), w1));
    if ((b + 1) % kByteExitBlocks == 0 && 16 * (b + 1) < stride) {
      const float partial = static_cast<float>(hsum_epi32_sse(acc)) * q.scale;
      if (partial > bound) return partial;
    }
  }
  return static_cast<float>(hsum_epi32_sse(acc)) * q.scale;
}
#else
inline float byte_gap_bound_generic(const std::uint8_t* lo, const std::uint8_t* hi, int step, const std::uint8_t* t_floor,
                                    const ByteCodeQuery& q, int stride, float bound) noexcept {
  return byte_gap_bound_portable(lo, hi, step, t_floor, q, stride, bound);
}
#endif

#ifdef POSEGRAFT_AVX2_DISPATCH
__attribute__((target("avx2"))) inline int hsum_epi32_avx2(__m256i a) noexcept {
  __m128i s = _mm_add_epi32(_mm256_castsi256_si128(a), _mm256_extracti128_si256(a, 1));
  s = _mm_add_epi32(s, _mm_shuffle_epi32(s, 0x4E));
  s = _mm_add_epi32(s, _mm_shuffle_epi32(s, 0xB1));
  return _mm_cvtsi128_si32(s);
}
// One block of 16 dimensions of the byte kernel.
__attribute__((target("avx2"))) inline __m256i byte_gap_block_avx2(__m256i acc, const std::uint8_t* lo, const std::uint8_t* hi, int step,
                                                                   const std::uint8_t* t_floor, const ByteCodeQuery& q, int b) noexcept {
  const __m128i l = _mm_loadu_si128(reinterpret_cast<const __m128i*>(lo + step * b));
  const __m128i h = _mm_loadu_si128(reinterpret_cast<const __m128i*>(hi + step * b));
  const __m128i tc = _mm_load_si128(reinterpret_cast<const __m128i*>(q.t_ceil + 16 * b));
  const __m128i tf = _mm_load_si128(reinterpret_cast<const __m128i*>(t_floor + 16 * b));
  const __m128i cap = _mm_set1_epi8(static_cast<char>(kByteGapCap));
  const __m256i g = _mm256_cvtepu8_epi16(_mm_min_epu8(_mm_or_si128(_mm_subs_epu8(l, tc), _mm_subs_epu8(tf, h)), cap));
  const __m256i w = _mm256_load_si256(reinterpret_cast<const __m256i*>(q.w + 16 * b));
  return _mm256_add_epi32(acc, _mm256_madd_epi16(_mm256_mullo_epi16(g, g), w));
}
// Unrolled by the exit-check period (kByteExitBlocks = 3); checks at the same blocks as
// the portable kernel, hence the same bits.
static_assert(kByteExitBlocks == 3, "byte_gap_bound_avx2 is unrolled by 3 blocks");
__attribute__((target("avx2"))) inline float byte_gap_bound_avx2(const std::uint8_t* lo, const std::uint8_t* hi, int step,
                                                                  const std::uint8_t* t_floor, const ByteCodeQuery& q, int stride,
                                                                  float bound) noexcept {
  __m256i acc = _mm256_setzero_si256();
  const int blocks = (stride + 15) / 16;
  int b = 0;
  for (; b + 3 <= blocks; b += 3) {
    acc = byte_gap_block_avx2(acc, lo, hi, step, t_floor, q, b);
    acc = byte_gap_block_avx2(acc, lo, hi, step, t_floor, q, b + 1);
    acc = byte_gap_block_avx2(acc, lo, hi, step, t_floor, q, b + 2);
    if (b + 3 < blocks) {
      const float partial = static_cast<float>(hsum_epi32_avx2(acc)) * q.scale;
      if (partial > bound) return partial;
    }
  }
  for (; b < blocks; ++b) acc = byte_gap_block_avx2(acc, lo, hi, step, t_floor, q, b);
  return static_cast<float>(hsum_epi32_avx2(acc)) * q.scale;
}
#endif

inline float byte_box_lower_bound_portable(const std::uint8_t* box, const ByteCodeQuery& q, int stride, float bound) noexcept {
  return byte_gap_bound_portable(box, box + 16, 32, q.t_floor, q, stride, bound);
}
inline float byte_box_lower_bound_generic(const std::uint8_t* box, const ByteCodeQuery& q, int stride, float bound) noexcept {
  return byte_gap_bound_generic(box, box + 16, 32, q.t_floor, q, stride, bound);
}
#ifdef POSEGRAFT_AVX2_DISPATCH
__attribute__((target("avx2"))) inline float byte_box_lower_bound_avx2(const std::uint8_t* box, const ByteCodeQuery& q, int stride,
                                                                        float bound) noexcept {
  return byte_gap_bound_avx2(box, box + 16, 32, q.t_floor, q, stride, bound);
}
#endif

// Byte rows: one code per dimension, c = floor((x - base) / step) (so the row lies in
// the cell [c, c + 1] of codes): the byte box [c, c + 1], with the upper gap
// max(floor(t') - c - 1, 0) = subs(t_floor_1, c) where t_floor_1 = max(floor(t') - 1, 0).
inline float byte_row_lower_bound_portable(const std::uint8_t* row, const ByteCodeQuery& q, const std::uint8_t* t_floor_1, int stride,
                                           float bound) noexcept {
  return byte_gap_bound_portable(row, row, 16, t_floor_1, q, stride, bound);
}
inline float byte_row_lower_bound_generic(const std::uint8_t* row, const ByteCodeQuery& q, const std::uint8_t* t_floor_1, int stride,
                                          float bound) noexcept {
  return byte_gap_bound_generic(row, row, 16, t_floor_1, q, stride, bound);
}
#ifdef POSEGRAFT_AVX2_DISPATCH
__attribute__((target("avx2"))) inline float byte_row_lower_bound_avx2(const std::uint8_t* row, const ByteCodeQuery& q,
                                                                        const std::uint8_t* t_floor_1, int stride, float bound) noexcept {
  return byte_gap_bound_avx2(row, row, 16, t_floor_1, q, stride, bound);
}
#endif

/// Lower bound of the weighted distance of one row from its byte codes (see above).
inline float byte_row_lower_bound(const std::uint8_t* row, const ByteCodeQuery& q, const std::uint8_t* t_floor_1, int stride,
                                  float bound) noexcept {
#ifdef POSEGRAFT_AVX2_DISPATCH
  if (cpu_has_avx2()) return byte_row_lower_bound_avx2(row, q, t_floor_1, stride, bound);
#endif
  return byte_row_lower_bound_generic(row, q, t_floor_1, stride, bound);
}

/// Lower bound of the weighted distance of every row inside a byte box (see above);
/// early exit as box_lower_bound.
inline float byte_box_lower_bound(const std::uint8_t* box, const ByteCodeQuery& q, int stride, float bound) noexcept {
#ifdef POSEGRAFT_AVX2_DISPATCH
  if (cpu_has_avx2()) return byte_box_lower_bound_avx2(box, q, stride, bound);
#endif
  return byte_box_lower_bound_generic(box, q, stride, bound);
}

inline void evaluate_hints(const PoseDatabase& db, const SearchQuery& q, TopK& out) noexcept {
  const int stride = db.feature_stride();
  for (int h = 0; h < q.hint_count; ++h) {
    const int s = q.hints[h];
    if (s < 0 || s >= db.sample_count()) continue;
    out.offer(weighted_distance(db.feature_row(s), q.target, q.weight, stride, out.bound()), s);
    if (q.stats) ++q.stats->rows;
  }
}

}  // namespace detail

/// The reference: the weighted distance of every row. Exact by definition.
class BruteForceSearch {
 public:
  explicit BruteForceSearch(const PoseDatabase& db) noexcept : db_(&db) {}
  const char* name() const noexcept { return "brute_force"; }
  std::size_t memory_bytes() const noexcept { return 0; }

  void search(const SearchQuery& q, TopK& out) const noexcept {
    out.reset(q.top_k);
    const int stride = db_->feature_stride();
    const int n = db_->sample_count();
    const float inf = std::numeric_limits<float>::infinity();
    const long long limit = q.work_limit > 0 ? std::max<long long>(q.work_limit, out.k) : n;
    for (int s = 0; s < n; ++s) {
      if (s >= limit) {
        out.complete = false;
        return;
      }
      out.offer(detail::weighted_distance(db_->feature_row(s), q.target, q.weight, stride, inf), s);
    }
  }

 private:
  const PoseDatabase* db_;
};

/// Exact search over a tree of bounding boxes (the default of ReplacementSolver).
/// Leaves are runs of consecutive samples of one clip (consecutive frames are close
/// in EVERY joint, so their box is tight in all 144 dimensions, which median splits
/// of single rows are not); the tree over the runs is built top-down by median
/// splits of the run centres (Options::split), flattened to `branching` children per
/// node. Boxes are stored as byte codes by default (Options::box_codes; the exactness
/// argument is at the top of this file). Rows stay in database order. Index memory:
/// 288 B per node plus, with byte rows, 144 B per sample (memory_bytes()).
/// Thread safety: see the top of this file (immutable after construction; search()
/// const, allocation-free, safe from any number of threads with their own TopK and
/// Scratch).
class BoxTreeSearch {
 public:
  enum class Split : unsigned char { far_pair, widest_dimension };
  /// How node boxes are stored: floats, or integer codes of a per-dimension frame
  /// (the database's extent), rounded outwards (measured: docs/benchmarks.md).
  enum class BoxCodes : unsigned char { float32, uint16, uint8 };
  struct Options {
    /// Samples per leaf run; 0 = by database size: 8, or 4 from kLargeDatabase samples
    /// (measured: docs/benchmarks.md).
    int leaf_size = 0;
    /// How a node's runs are split in two (measured: docs/benchmarks.md).
    Split split = Split::far_pair;
    /// Children per node, a power of two: the binary split tree is flattened so that
    /// the boxes of a node's children are contiguous and scanned in one pass
    /// (measured: docs/benchmarks.md); 0 = by database size: 8, or 16 from
    /// kLargeDatabase samples.
    int branching = 0;
    /// Best-first also when warm-start hints exist (measured: docs/benchmarks.md).
    bool best_first_always = false;
    /// Box storage (measured: docs/benchmarks.md).
    BoxCodes box_codes = BoxCodes::uint8;
    /// With byte boxes: byte codes of every row too (one byte per dimension, 144 B
    /// per sample), whose lower bound is checked before the float distance. 1 = on,
    /// 0 = off, -1 = on when leaves have 8 samples or more (with leaves of 4 they saved
    /// nothing measurable: docs/benchmarks.md).
    int byte_rows = -1;
  };

  /// From this many samples the automatic options take leaves of 4 and 16 children:
  /// the tighter boxes of smaller leaves pay for their number in a dense database, not in
  /// a small one (measured: docs/benchmarks.md, "Ideas measured").
  static constexpr int kLargeDatabase = 500000;

  explicit BoxTreeSearch(const PoseDatabase& db) : BoxTreeSearch(db, Options{}) {}
  BoxTreeSearch(const PoseDatabase& db, Options options);

  const char* name() const noexcept { return "box_tree"; }
  std::size_t memory_bytes() const noexcept {
    return boxes_.capacity() * sizeof(float) + codes8_.capacity() + codes16_.capacity() * sizeof(std::uint16_t) +
           row_codes_.capacity() + nodes_.capacity() * sizeof(Node) + (code_base_.capacity() + code_step_.capacity()) * sizeof(double);
  }
  int node_count() const noexcept { return static_cast<int>(nodes_.size()); }

  /// Pending node of a traversal: a node and its box lower bound.
  struct Entry {
    int node;
    float bound;
  };

  /// Per-solver scratch of the best-first traversal: room for every node (each is
  /// pushed at most once), allocated at setup.
  struct Scratch {
    explicit Scratch(const BoxTreeSearch& tree) : heap(tree.nodes_.size() + 1) {}
    std::vector<Entry> heap;
  };

  /// Depth-first, nearest child first (no scratch needed).
  void search(const SearchQuery& q, TopK& out) const noexcept;
  /// Best-first (smallest lower bound first) at a cold start, when no hint gives a
  /// bound, so that only nodes below the final k-th cost are expanded, and with a
  /// work limit from kLargeDatabase samples; depth-first otherwise (measured:
  /// docs/benchmarks.md).
  void search(const SearchQuery& q, TopK& out, Scratch& scratch) const noexcept;

  /// Testing aid (setup time, allocates): the lower bounds this tree computes for query
  /// q, per sample s: `box[s]` = the largest bound of the boxes of the nodes above s
  /// (its leaf included), `row[s]` = the bound of s's byte codes (0 without byte rows).
  /// Exactness needs both <= the weighted distance of s.
  void sample_bounds(const SearchQuery& q, std::vector<float>& box, std::vector<float>& row) const;

 private:
  struct Node {
    int first = 0;        // leaf: first sample of the run
    int count = 0;        // leaf: samples in the run
    int child_begin = 0;  // children are nodes child_begin .. child_begin + child_count - 1
    int child_count = 0;  // 0 = leaf
  };
  struct BinaryNode {
    int first, count, right;  // right child (left = next node), -1 = leaf
  };
  struct Run {
    int first, count;
  };

  static int build(const PoseDatabase& db, Split split, std::vector<BinaryNode>& out, const std::vector<Run>& runs,
                   const std::vector<float>& centres, std::vector<int>& order, std::vector<float>& key, int begin, int end);
  // One box (detail::box_floats floats) per node; a node's children are contiguous.
  const float* box(int node) const noexcept { return boxes_.data() + static_cast<std::size_t>(node) * static_cast<std::size_t>(box_floats_); }
  template <class Code>
  const Code* code_box(const detail::aligned_vector<Code>& codes, int node) const noexcept {
    return codes.data() + static_cast<std::size_t>(node) * static_cast<std::size_t>(box_codes_);
  }
  template <class Code>
  void encode_boxes(detail::aligned_vector<Code>& codes);
  void prepare_codes(const SearchQuery& q, detail::CodeQuery& cq) const noexcept;
  void prepare_bytes(const SearchQuery& q, detail::ByteCodeQuery& bq) const noexcept;
  // The traversals, over any box lower bound `bound_of(node, current k-th cost)`.
  // Leaves: `row_bound(sample, current k-th cost)` is checked before each float
  // distance unless it is NoRowBound.
  struct NoRowBound {
    float operator()(int, float) const noexcept { return 0.f; }
  };
  // SearchQuery::work_limit, checked by both traversals before each node: true (and
  // out.complete = false) once `work` units are spent and out holds top_k samples.
  static bool cut_by_work_limit(const SearchQuery& q, long long work, TopK& out) noexcept {
    if (q.work_limit <= 0 || work < q.work_limit || out.count < out.k) return false;
    out.complete = false;
    return true;
  }
  template <class RowBound>
  void evaluate_leaf(const SearchQuery& q, TopK& out, const Node& leaf, const RowBound& row_bound) const noexcept;
  template <class BoundOf, class RowBound>
  void depth_first(const SearchQuery& q, TopK& out, const BoundOf& bound_of, const RowBound& row_bound) const noexcept;
  template <class BoundOf, class RowBound>
  void best_first(const SearchQuery& q, TopK& out, Entry* heap, const BoundOf& bound_of, const RowBound& row_bound) const noexcept;
  template <class Visit>
  void traverse(const SearchQuery& q, const Visit& visit) const noexcept;

  const PoseDatabase* db_;
  Options options_;
  int stride_ = 0;
  int box_floats_ = 0;
  int box_codes_ = 0;
  std::vector<Node> nodes_;
  detail::aligned_vector<float> boxes_;          // BoxCodes::float32
  detail::aligned_vector<std::uint8_t> codes8_;  // BoxCodes::uint8
  detail::aligned_vector<std::uint16_t> codes16_;
  std::vector<double> code_base_, code_step_;    // the code frame, per dimension (stride)
  detail::aligned_vector<std::uint8_t> row_codes_;  // Options::byte_rows: sample_count x padded stride
  int row_code_stride_ = 0;
};

/// Exact search over Motion Matching's boxes of consecutive samples: a box per run of
/// 16 samples and one per run of 128, scanned in database order.
class RunBoxSearch {
 public:
  explicit RunBoxSearch(const PoseDatabase& db);
  const char* name() const noexcept { return "run_boxes"; }
  std::size_t memory_bytes() const noexcept { return (small_.capacity() + large_.capacity()) * sizeof(float); }
  void search(const SearchQuery& q, TopK& out) const noexcept;

  static constexpr int kSmall = 16;
  static constexpr int kLarge = 128;

 private:
  const PoseDatabase* db_;
  int stride_ = 0;
  int box_floats_ = 0;
  detail::aligned_vector<float> small_, large_;
};

// ---------------------------------------------------------------------------
// Implementation
// ---------------------------------------------------------------------------

namespace detail {

inline float& box_lo(float* box, int d) noexcept { return box[2 * (d / 16 * 16) + d % 16]; }
inline float& box_hi(float* box, int d) noexcept { return box[2 * (d / 16 * 16) + 16 + d % 16]; }

/// The box (layout of box_lower_bound) of `count` rows.
inline void box_of_rows(const float* rows, int count, int stride, float* box) noexcept {
  std::fill(box, box + box_floats(stride), 0.f);
  for (int d = 0; d < stride; ++d) {
    box_lo(box, d) = std::numeric_limits<float>::infinity();
    box_hi(box, d) = -std::numeric_limits<float>::infinity();
  }
  for (int r = 0; r < count; ++r) {
    const float* x = rows + static_cast<std::size_t>(r) * static_cast<std::size_t>(stride);
    for (int d = 0; d < stride; ++d) {
      box_lo(box, d) = std::min(box_lo(box, d), x[d]);
      box_hi(box, d) = std::max(box_hi(box, d), x[d]);
    }
  }
}

/// Grows `box` to contain `other` (same layout).
inline void box_union(float* box, const float* other, int stride) noexcept {
  for (int d = 0; d < stride; ++d) {
    const int i = 2 * (d / 16 * 16) + d % 16;
    box[i] = std::min(box[i], other[i]);
    box[i + 16] = std::max(box[i + 16], other[i + 16]);
  }
}

}  // namespace detail

inline BoxTreeSearch::BoxTreeSearch(const PoseDatabase& db, Options options)
    : db_(&db), options_(options), stride_(db.feature_stride()) {
  const int n = db.sample_count();
  if (options_.leaf_size < 1) options_.leaf_size = n >= kLargeDatabase ? 4 : 8;
  if (options_.branching < 1) options_.branching = n >= kLargeDatabase ? 16 : 8;
  if (n == 0) return;
  // Runs: consecutive samples linked by successor(), cut every leaf_size samples.
  std::vector<Run> runs;
  for (int s = 0; s < n;) {
    int count = 1;
    while (count < options_.leaf_size && s + count < n && db.successor(s + count - 1) == s + count) ++count;
    runs.push_back(Run{s, count});
    s += count;
  }
  const int dim = db.feature_dimension();
  std::vector<float> centres(runs.size() * static_cast<std::size_t>(dim));
  box_floats_ = detail::box_floats(stride_);
  std::vector<float> b(static_cast<std::size_t>(box_floats_));
  for (std::size_t r = 0; r < runs.size(); ++r) {
    detail::box_of_rows(db.feature_row(runs[r].first), runs[r].count, stride_, b.data());
    for (int d = 0; d < dim; ++d)
      centres[r * static_cast<std::size_t>(dim) + static_cast<std::size_t>(d)] = 0.5f * (detail::box_lo(b.data(), d) + detail::box_hi(b.data(), d));
  }
  std::vector<int> order(runs.size());
  std::iota(order.begin(), order.end(), 0);
  std::vector<BinaryNode> binary;
  binary.reserve(2 * runs.size());
  std::vector<float> key(runs.size());
  build(db, options_.split, binary, runs, centres, order, key, 0, static_cast<int>(runs.size()));
  // Flatten: the children of a node are its binary descendants log2(branching) levels
  // down (or the leaves met before), stored contiguously, breadth first.
  int levels = 0;
  while ((2 << levels) <= std::max(2, options_.branching) && levels < 4) ++levels;
  std::vector<int> source;  // binary node of each final node
  source.push_back(0);
  nodes_.push_back(Node{});
  for (std::size_t i = 0; i < nodes_.size(); ++i) {
    const BinaryNode& b = binary[static_cast<std::size_t>(source[i])];
    if (b.right < 0) {
      nodes_[i].first = b.first;
      nodes_[i].count = b.count;
      continue;
    }
    int frontier[16];
    int count = 1;
    frontier[0] = source[i];
    for (int l = 0; l < levels; ++l) {
      int next[16];
      int m = 0;
      for (int f = 0; f < count; ++f) {
        const BinaryNode& c = binary[static_cast<std::size_t>(frontier[f])];
        if (c.right < 0) {
          next[m++] = frontier[f];
        } else {
          next[m++] = frontier[f] + 1;
          next[m++] = c.right;
        }
      }
      std::copy(next, next + m, frontier);
      count = m;
    }
    nodes_[i].child_begin = static_cast<int>(nodes_.size());
    nodes_[i].child_count = count;
    for (int f = 0; f < count; ++f) {
      source.push_back(frontier[f]);
      nodes_.push_back(Node{});
    }
  }
  const auto bf = static_cast<std::size_t>(box_floats_);
  boxes_.resize(nodes_.size() * bf);
  // Boxes bottom-up (children come after their parent).
  for (int i = static_cast<int>(nodes_.size()) - 1; i >= 0; --i) {
    const Node& nd = nodes_[static_cast<std::size_t>(i)];
    float* bp = boxes_.data() + static_cast<std::size_t>(i) * bf;
    if (nd.child_count == 0) {
      detail::box_of_rows(db.feature_row(nd.first), nd.count, stride_, bp);
      continue;
    }
    std::copy(box(nd.child_begin), box(nd.child_begin) + box_floats_, bp);
    for (int c = nd.child_begin + 1; c < nd.child_begin + nd.child_count; ++c) detail::box_union(bp, box(c), stride_);
  }
  if (options_.box_codes == BoxCodes::float32) return;
  if (options_.box_codes == BoxCodes::uint8) encode_boxes(codes8_);
  else encode_boxes(codes16_);
  if (options_.byte_rows < 0) options_.byte_rows = options_.leaf_size >= 8 ? 1 : 0;
  if (options_.box_codes == BoxCodes::uint8 && options_.byte_rows > 0) {
    // c = floor((x - base) / step - 1e-7): the row lies in [c, c + 1 + 1e-7] in codes
    // (the double rounding is ~1e-11 codes). The query's floor(t' - 1e-6) has the
    // larger margin, so the upper gap floor(t' - 1e-6) - 1 - c stays below the real one.
    row_code_stride_ = (stride_ + 15) / 16 * 16;
    row_codes_.assign(static_cast<std::size_t>(n) * static_cast<std::size_t>(row_code_stride_), std::uint8_t{0});
    for (int s = 0; s < n; ++s) {
      const float* x = db.feature_row(s);
      std::uint8_t* c = row_codes_.data() + static_cast<std::size_t>(s) * static_cast<std::size_t>(row_code_stride_);
      for (int d = 0; d < stride_; ++d) {
        const auto du = static_cast<std::size_t>(d);
        const double v = std::floor((static_cast<double>(x[d]) - code_base_[du]) / code_step_[du] - 1e-7);
        c[d] = static_cast<std::uint8_t>(std::min(255.0, std::max(0.0, v)));
      }
    }
  }
  boxes_ = detail::aligned_vector<float>();  // the codes replace the float boxes
}

template <class Code>
void BoxTreeSearch::encode_boxes(detail::aligned_vector<Code>& codes) {
  // Frame: the root box (the database's extent) cut into L steps per dimension. In
  // real arithmetic code c stands for base + c * step; lower corners are rounded down
  // and upper corners up with a margin of 1e-6 codes, far above the double rounding
  // of (v - base) / step (|v| <= ~1, codes <= 65535: error ~1e-11 codes), so every
  // coded box contains its float box. Codes 0 and L stand for the extent itself.
  const double levels = static_cast<double>(std::numeric_limits<Code>::max());
  const auto su = static_cast<std::size_t>(stride_);
  code_base_.assign(su, 0.0);
  code_step_.assign(su, 1.0);
  const float* root = box(0);
  for (int d = 0; d < stride_; ++d) {
    const int i = 2 * (d / 16 * 16) + d % 16;
    const double lo = root[i], hi = root[i + 16];
    code_base_[static_cast<std::size_t>(d)] = lo;
    const double range = hi - lo;
    code_step_[static_cast<std::size_t>(d)] = range > 1e-12 ? range / levels * (1.0 + 1e-9) : 1.0;
  }
  box_codes_ = detail::box_codes(stride_);
  codes.assign(nodes_.size() * static_cast<std::size_t>(box_codes_), Code{0});
  for (std::size_t n = 0; n < nodes_.size(); ++n) {
    const float* b = box(static_cast<int>(n));
    Code* c = codes.data() + n * static_cast<std::size_t>(box_codes_);
    for (int d = 0; d < stride_; ++d) {
      const int i = 2 * (d / 16 * 16) + d % 16;
      const double base = code_base_[static_cast<std::size_t>(d)], step = code_step_[static_cast<std::size_t>(d)];
      const double lo = std::floor((static_cast<double>(b[i]) - base) / step - 1e-6);
      const double hi = std::ceil((static_cast<double>(b[i + 16]) - base) / step + 1e-6);
      c[i] = static_cast<Code>(std::min(levels, std::max(0.0, lo)));
      c[i + 16] = static_cast<Code>(std::min(levels, std::max(0.0, hi)));
    }
  }
}

inline void BoxTreeSearch::prepare_codes(const SearchQuery& q, detail::CodeQuery& cq) const noexcept {
  // t' = (t - base) / step in double, rounded outwards to floats; w' = w step^2 shrunk
  // by 2^-12 (the margin of the exactness note), rounded down.
  const double shrink = 1.0 - 1.0 / 4096.0;
  const float inf = std::numeric_limits<float>::infinity();
  for (int d = 0; d < stride_; ++d) {
    const auto du = static_cast<std::size_t>(d);
    const double t = (static_cast<double>(q.target[d]) - code_base_[du]) / code_step_[du];
    const float f = static_cast<float>(t);
    cq.t_up[d] = static_cast<double>(f) >= t ? f : std::nextafter(f, inf);
    cq.t_dn[d] = static_cast<double>(f) <= t ? f : std::nextafter(f, -inf);
    const double w = static_cast<double>(q.weight[d]) * code_step_[du] * code_step_[du] * shrink;
    const float g = static_cast<float>(w);
    cq.w[d] = static_cast<double>(g) <= w ? g : std::nextafter(g, 0.f);
  }
}

inline int BoxTreeSearch::build(const PoseDatabase& db, Split split, std::vector<BinaryNode>& nodes, const std::vector<Run>& runs,
                                const std::vector<float>& centres, std::vector<int>& order, std::vector<float>& key, int begin,
                                int end) {
  // Median splits: depth <= ceil(log2(run count)) <= 31.
  const int index = static_cast<int>(nodes.size());
  if (end - begin == 1) {
    const Run& r = runs[static_cast<std::size_t>(order[static_cast<std::size_t>(begin)])];
    nodes.push_back(BinaryNode{r.first, r.count, -1});
    return index;
  }
  nodes.push_back(BinaryNode{0, 0, -1});
  const int dim = db.feature_dimension();
  const auto du = static_cast<std::size_t>(dim);
  const int count = end - begin;
  const int mid = begin + count / 2;
  auto centre = [&](int r) { return centres.data() + static_cast<std::size_t>(r) * du; };
  auto sq = [&](const float* a, const float* b) {
    float s = 0.f;
    for (int d = 0; d < dim; ++d) s += (a[d] - b[d]) * (a[d] - b[d]);
    return s;
  };
  if (split == Split::widest_dimension) {
    const int step = std::max(1, count / 512);
    int best_dim = 0;
    float best_spread = -1.f;
    for (int d = 0; d < dim; ++d) {
      float lo = std::numeric_limits<float>::infinity(), hi = -lo;
      for (int r = begin; r < end; r += step) {
        const float v = centre(order[static_cast<std::size_t>(r)])[d];
        lo = std::min(lo, v);
        hi = std::max(hi, v);
      }
      if (hi - lo > best_spread) {
        best_spread = hi - lo;
        best_dim = d;
      }
    }
    const auto bd = static_cast<std::size_t>(best_dim);
    std::nth_element(order.begin() + begin, order.begin() + mid, order.begin() + end, [&](int a, int b) {
      const float va = centres[static_cast<std::size_t>(a) * du + bd], vb = centres[static_cast<std::size_t>(b) * du + bd];
      return va < vb || (va == vb && a < b);
    });
  } else {
    // Far-pair direction (an approximate principal axis): from the first centre to
    // the farthest one (b), from b to the farthest one (c); split at the median of
    // the projections on c - b. Adapts to the data's low intrinsic dimension, which
    // axis-aligned splits of 144 dimensions do not.
    const int step = std::max(1, count / 2048);
    auto farthest = [&](const float* from) {
      int best = order[static_cast<std::size_t>(begin)];
      float bd = -1.f;
      for (int r = begin; r < end; r += step) {
        const int c = order[static_cast<std::size_t>(r)];
        const float d = sq(from, centre(c));
        if (d > bd) {
          bd = d;
          best = c;
        }
      }
      return best;
    };
    const int b = farthest(centre(order[static_cast<std::size_t>(begin)]));
    const int c = farthest(centre(b));
    std::vector<float> axis(du);
    for (int d = 0; d < dim; ++d) axis[static_cast<std::size_t>(d)] = centre(c)[d] - centre(b)[d];
    for (int r = begin; r < end; ++r) {
      const float* x = centre(order[static_cast<std::size_t>(r)]);
      float p = 0.f;
      for (int d = 0; d < dim; ++d) p += axis[static_cast<std::size_t>(d)] * x[d];
      key[static_cast<std::size_t>(order[static_cast<std::size_t>(r)])] = p;
    }
    std::nth_element(order.begin() + begin, order.begin() + mid, order.begin() + end, [&](int a, int b2) {
      const float va = key[static_cast<std::size_t>(a)], vb = key[static_cast<std::size_t>(b2)];
      return va < vb || (va == vb && a < b2);
    });
  }
  build(db, split, nodes, runs, centres, order, key, begin, mid);
  const int right = build(db, split, nodes, runs, centres, order, key, mid, end);
  nodes[static_cast<std::size_t>(index)].right = right;
  return index;
}

inline void BoxTreeSearch::prepare_bytes(const SearchQuery& q, detail::ByteCodeQuery& bq) const noexcept {
  const int padded = (stride_ + 15) / 16 * 16;
  const int blocks = padded / 16;
  // Integer weights small enough that S = sum wq g^2 (g <= 181) fits 31 bits in total.
  const double wq_max =
      std::min(32767.0, std::floor(2147483647.0 / (16.0 * detail::kByteGapCap * detail::kByteGapCap * static_cast<double>(blocks))));
  double w_max = 0.0;
  for (int d = 0; d < stride_; ++d) {
    const auto du = static_cast<std::size_t>(d);
    w_max = std::max(w_max, static_cast<double>(q.weight[d]) * code_step_[du] * code_step_[du]);
  }
  const double scale = w_max > 0.0 ? w_max / wq_max : 0.0;
  for (int d = 0; d < padded; ++d) {
    bq.t_ceil[d] = bq.t_floor[d] = bq.t_floor_1[d] = 0;
    bq.w[d] = 0;
    if (d >= stride_ || scale == 0.0) continue;
    const auto du = static_cast<std::size_t>(d);
    // t' in codes; the 1e-6 margins cover the double rounding (~1e-11 codes)
    const double t = (static_cast<double>(q.target[d]) - code_base_[du]) / code_step_[du];
    bq.t_ceil[d] = static_cast<std::uint8_t>(std::min(255.0, std::max(0.0, std::ceil(t + 1e-6))));
    bq.t_floor[d] = static_cast<std::uint8_t>(std::min(255.0, std::max(0.0, std::floor(t - 1e-6))));
    bq.t_floor_1[d] = static_cast<std::uint8_t>(std::min(255.0, std::max(0.0, std::floor(t - 1e-6) - 1.0)));
    const double w = static_cast<double>(q.weight[d]) * code_step_[du] * code_step_[du];
    bq.w[d] = static_cast<std::int16_t>(std::min(wq_max, std::floor(w / scale)));
  }
  // float(S) * scale_f must stay below the real sum of the bounds: shrink by 2^-12.
  const double shrunk = scale * (1.0 - 1.0 / 4096.0);
  const float f = static_cast<float>(shrunk);
  bq.scale = static_cast<double>(f) <= shrunk ? f : std::nextafter(f, 0.f);
}

template <class RowBound>
void BoxTreeSearch::evaluate_leaf(const SearchQuery& q, TopK& out, const Node& leaf, const RowBound& row_bound) const noexcept {
  for (int s = leaf.first; s < leaf.first + leaf.count; ++s) {
    if constexpr (!std::is_same<RowBound, NoRowBound>::value) {
      if (q.stats) ++q.stats->row_bounds;
      if (row_bound(s, out.bound()) > out.bound()) continue;
    }
    out.offer(detail::weighted_distance(db_->feature_row(s), q.target, q.weight, stride_, out.bound()), s);
    if (q.stats) ++q.stats->rows;
  }
}

template <class BoundOf, class RowBound>
void BoxTreeSearch::depth_first(const SearchQuery& q, TopK& out, const BoundOf& bound_of, const RowBound& row_bound) const noexcept {
  // Depth-first, nearest child first. Each level leaves at most branching - 1 pending
  // siblings on the stack and the flattened depth is <= 32 binary levels.
  Entry stack[16 * 33 + 1];
  int top = 0;
  stack[top++] = Entry{0, bound_of(0, out.bound())};
  if (q.stats) ++q.stats->boxes;
  long long work = q.hint_count + 1;
  while (top > 0) {
    const Entry e = stack[--top];
    if (e.bound > out.bound()) continue;
    if (cut_by_work_limit(q, work, out)) return;
    const Node& nd = nodes_[static_cast<std::size_t>(e.node)];
    work += nd.child_count == 0 ? nd.count : nd.child_count;  // rows of a leaf, else child bounds
    if (nd.child_count == 0) {
      evaluate_leaf(q, out, nd, row_bound);
      continue;
    }
    const float bound = out.bound();
    Entry kids[16];
    int m = 0;
    for (int c = nd.child_begin; c < nd.child_begin + nd.child_count; ++c) {
      const float b = bound_of(c, bound);
      if (b > bound) continue;
      // insertion in decreasing bound order, so that the nearest child is pushed last
      int i = m++;
      while (i > 0 && kids[i - 1].bound < b) {
        kids[i] = kids[i - 1];
        --i;
      }
      kids[i] = Entry{c, b};
    }
    if (q.stats) q.stats->boxes += nd.child_count;
    for (int i = 0; i < m; ++i) stack[top++] = kids[i];
  }
}

template <class BoundOf, class RowBound>
void BoxTreeSearch::best_first(const SearchQuery& q, TopK& out, Entry* heap, const BoundOf& bound_of,
                               const RowBound& row_bound) const noexcept {
  std::size_t size = 0;
  const auto later = [](const Entry& a, const Entry& b) { return a.bound > b.bound || (a.bound == b.bound && a.node > b.node); };
  heap[size++] = Entry{0, bound_of(0, out.bound())};
  if (q.stats) ++q.stats->boxes;
  long long work = q.hint_count + 1;
  while (size > 0) {
    std::pop_heap(heap, heap + size, later);
    Entry e = heap[--size];
    if (e.bound > out.bound()) break;  // every other pending bound is at least as large
    // One node, or while out holds fewer than top_k samples a dive: the nearest child
    // next, down to a leaf, its siblings waiting in the heap. Without it a cold start in a
    // large tree pops thousands of near-equal bounds level by level before its first
    // leaf (1M poses: ~7,800 box bounds, past any work limit, which only cuts once out is
    // full). Which nodes dive depends on the query alone, never on the work limit, so a
    // larger limit still sees a superset.
    for (;;) {
      if (cut_by_work_limit(q, work, out)) return;
      const Node& nd = nodes_[static_cast<std::size_t>(e.node)];
      work += nd.child_count == 0 ? nd.count : nd.child_count;  // rows of a leaf, else child bounds
      if (nd.child_count == 0) {
        evaluate_leaf(q, out, nd, row_bound);
        break;
      }
      const bool dive = out.count < out.k;
      const float bound = out.bound();
      Entry nearest{-1, std::numeric_limits<float>::infinity()};
      for (int c = nd.child_begin; c < nd.child_begin + nd.child_count; ++c) {
        Entry child{c, bound_of(c, bound)};
        if (child.bound > bound) continue;
        if (dive && (nearest.node < 0 || later(nearest, child))) std::swap(nearest, child);
        if (child.node < 0) continue;
        heap[size++] = child;
        std::push_heap(heap, heap + size, later);
      }
      if (q.stats) q.stats->boxes += nd.child_count;
      if (nearest.node < 0) break;
      e = nearest;
    }
  }
}

template <class Visit>
void BoxTreeSearch::traverse(const SearchQuery& q, const Visit& visit) const noexcept {
  // visit(bound_of, row_bound) with the kernels of this tree's box storage.
  if (options_.box_codes == BoxCodes::float32) {
    visit([&](int node, float bound) { return detail::box_lower_bound(box(node), q.target, q.weight, stride_, bound); }, NoRowBound{});
    return;
  }
  if (options_.box_codes == BoxCodes::uint8) {
    detail::ByteCodeQuery bq;
    prepare_bytes(q, bq);
    const auto bound_of = [&](int node, float bound) { return detail::byte_box_lower_bound(code_box(codes8_, node), bq, stride_, bound); };
    if (row_codes_.empty()) {
      visit(bound_of, NoRowBound{});
    } else {
      visit(bound_of, [&](int s, float bound) {
        return detail::byte_row_lower_bound(row_codes_.data() + static_cast<std::size_t>(s) * static_cast<std::size_t>(row_code_stride_), bq,
                                            bq.t_floor_1, stride_, bound);
      });
    }
    return;
  }
  detail::CodeQuery cq;
  prepare_codes(q, cq);
  visit([&](int node, float bound) { return detail::code_box_lower_bound(code_box(codes16_, node), cq, stride_, bound); }, NoRowBound{});
}

inline void BoxTreeSearch::sample_bounds(const SearchQuery& q, std::vector<float>& box, std::vector<float>& row) const {
  box.assign(static_cast<std::size_t>(db_->sample_count()), 0.f);
  row.assign(box.size(), 0.f);
  if (nodes_.empty()) return;
  const float inf = std::numeric_limits<float>::infinity();
  traverse(q, [&](const auto& bound_of, const auto& row_bound) {
    std::vector<Entry> pending{Entry{0, bound_of(0, inf)}};
    while (!pending.empty()) {
      const Entry e = pending.back();
      pending.pop_back();
      const Node& nd = nodes_[static_cast<std::size_t>(e.node)];
      for (int c = nd.child_begin; c < nd.child_begin + nd.child_count; ++c) pending.push_back(Entry{c, std::max(e.bound, bound_of(c, inf))});
      for (int s = nd.first; nd.child_count == 0 && s < nd.first + nd.count; ++s) {
        box[static_cast<std::size_t>(s)] = e.bound;
        row[static_cast<std::size_t>(s)] = row_bound(s, inf);
      }
    }
  });
}

inline void BoxTreeSearch::search(const SearchQuery& q, TopK& out) const noexcept {
  out.reset(q.top_k);
  if (nodes_.empty()) return;
  detail::evaluate_hints(*db_, q, out);
  traverse(q, [&](const auto& bound_of, const auto& row_bound) { depth_first(q, out, bound_of, row_bound); });
}

inline void BoxTreeSearch::search(const SearchQuery& q, TopK& out, Scratch& scratch) const noexcept {
  // Best-first at cold starts, and in a large database (kLargeDatabase samples) whenever
  // a work limit may cut the search: it looks at the nodes in order of their bound, so
  // what it has seen when cut is the most promising part of the database, where the
  // depth-first descent from the hints is still among near-duplicates. In smaller
  // databases the depth-first search has usually found the answer when cut and costs
  // less per unit of work (measured: docs/benchmarks.md, "A work limit per frame").
  const bool by_bound = q.hint_count == 0 || options_.best_first_always || (q.work_limit > 0 && db_->sample_count() >= kLargeDatabase);
  if (!by_bound || scratch.heap.size() < nodes_.size() + 1) {
    search(q, out);
    return;
  }
  out.reset(q.top_k);
  if (nodes_.empty()) return;
  detail::evaluate_hints(*db_, q, out);
  Entry* heap = scratch.heap.data();
  traverse(q, [&](const auto& bound_of, const auto& row_bound) { best_first(q, out, heap, bound_of, row_bound); });
}

inline RunBoxSearch::RunBoxSearch(const PoseDatabase& db)
    : db_(&db), stride_(db.feature_stride()), box_floats_(detail::box_floats(db.feature_stride())) {
  const int n = db.sample_count();
  const int small = (n + kSmall - 1) / kSmall, large = (n + kLarge - 1) / kLarge;
  const auto bf = static_cast<std::size_t>(box_floats_);
  small_.resize(static_cast<std::size_t>(small) * bf);
  large_.resize(static_cast<std::size_t>(large) * bf);
  for (int b = 0; b < small; ++b)
    detail::box_of_rows(db.feature_row(b * kSmall), std::min(kSmall, n - b * kSmall), stride_, small_.data() + static_cast<std::size_t>(b) * bf);
  for (int b = 0; b < large; ++b)
    detail::box_of_rows(db.feature_row(b * kLarge), std::min(kLarge, n - b * kLarge), stride_, large_.data() + static_cast<std::size_t>(b) * bf);
}

inline void RunBoxSearch::search(const SearchQuery& q, TopK& out) const noexcept {
  out.reset(q.top_k);
  detail::evaluate_hints(*db_, q, out);
  const int n = db_->sample_count();
  const auto bf = static_cast<std::size_t>(box_floats_);
  const int large = (n + kLarge - 1) / kLarge;
  for (int L = 0; L < large; ++L) {
    if (q.stats) ++q.stats->boxes;
    if (detail::box_lower_bound(large_.data() + static_cast<std::size_t>(L) * bf, q.target, q.weight, stride_, out.bound()) > out.bound())
      continue;
    const int s_end = std::min(n, (L + 1) * kLarge);
    for (int first = L * kLarge; first < s_end; first += kSmall) {
      const std::size_t b = static_cast<std::size_t>(first / kSmall);
      if (q.stats) ++q.stats->boxes;
      if (detail::box_lower_bound(small_.data() + b * bf, q.target, q.weight, stride_, out.bound()) > out.bound()) continue;
      const int last = std::min(s_end, first + kSmall);
      if (q.stats) q.stats->rows += last - first;
      for (int s = first; s < last; ++s)
        out.offer(detail::weighted_distance(db_->feature_row(s), q.target, q.weight, stride_, out.bound()), s);
    }
  }
}

}  // namespace posegraft
