// posegraft/runtime/search_flann.hpp -- FLANN-backed search policies for
// ReplacementSolver (see search.hpp for the policy interface).
//
// FLANN indexes a FIXED metric (here plain L2), while Eq. 1 has per-query diagonal
// weights (alpha w^dist for confident joints, beta w^diff or 0 for the others). A
// FLANN answer is therefore a candidate generator, and each policy says what it
// guarantees:
//
//   FlannKdTreeSearch<true>   FLANN KDTreeSingleIndex, eps = 0: EXACT in FLANN's
//                             metric (L2 over the full 144-float row; zero-weight
//                             dimensions filled with the database mean). The K best
//                             under L2 are re-ranked with the Eq. 1 weights, so the
//                             result is the Eq. 1 argmin only when the weights are
//                             uniform (default weights with a previous output).
//   FlannKdTreeSearch<false>  FLANN KDTreeIndex (4 randomized trees, 256 checks):
//                             APPROXIMATE even in FLANN's metric, then re-ranked.
//   FlannCandidateSearch      APPROXIMATE: rows projected on their 16 main principal
//                             axes (PCA of the rows), FLANN KDTreeSingleIndex there
//                             (exact in the projection, eps = 0), the 64 nearest
//                             projected rows re-ranked exactly with Eq. 1.
//   FlannSeededBoxTreeSearch  EXACT (Eq. 1 argmin, like the default): the projected
//                             FLANN candidates are only a seed -- evaluated first,
//                             they give the exact box-tree search a tight bound at the
//                             first query of a sequence, when no warm start exists.
//                             With warm-start hints FLANN is skipped.
//
// FLANN keeps pointers: its indices point into rows it does not own (the database's
// rows, or the projected rows these policies own). The policies are neither copyable
// nor movable (the solver holds them through shared_ptr), so those rows never move,
// and the PoseDatabase must outlive them.
// FLANN allocates on every query (KDTreeSingleIndex: a distance vector;
// KDTreeIndex: a heap and a visited bitset; the result set): these policies are NOT
// allocation-free and, unlike the default, do not fit the per-frame contract; our own
// part of the query (output buffers, projection) uses fixed stack arrays.
//
// Thread safety: search() is const; FLANN's const knnSearch on a built index is safe
// for concurrent readers (it keeps no per-query state in the index). The policies are
// immutable after construction.
#pragma once

#include "posegraft/runtime/search.hpp"
#include "posegraft/setup/pose_database.hpp"

#include <flann/flann.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <memory>
#include <vector>

namespace posegraft {

namespace detail {

/// Principal axes of the rows (Jacobi eigen-decomposition of their covariance,
/// estimated on at most 50,000 evenly spaced rows): `axes` holds the `count` axes of
/// largest variance, each `dim` floats.
struct RowProjection {
  int dim = 0, count = 0;
  std::vector<float> mean;  // dim
  std::vector<float> axes;  // count x dim

  RowProjection() = default;
  RowProjection(const PoseDatabase& db, int axes_wanted);
  /// Projection of row x (dim floats) onto the axes.
  void project(const float* x, float* out) const noexcept {
    for (int a = 0; a < count; ++a) {
      const float* ax = axes.data() + static_cast<std::size_t>(a) * static_cast<std::size_t>(dim);
      float s = 0.f;
      for (int d = 0; d < dim; ++d) s += ax[d] * (x[d] - mean[static_cast<std::size_t>(d)]);
      out[a] = s;
    }
  }
};

inline RowProjection::RowProjection(const PoseDatabase& db, int axes_wanted) {
  dim = db.feature_dimension();
  count = std::max(1, std::min(axes_wanted, dim));
  const auto du = static_cast<std::size_t>(dim);
  mean.assign(du, 0.f);
  axes.assign(static_cast<std::size_t>(count) * du, 0.f);
  const int n = db.sample_count();
  if (n == 0 || dim == 0) return;
  const int step = std::max(1, n / 50000);
  std::vector<double> m(du, 0.0), cov(du * du, 0.0);
  int used = 0;
  for (int s = 0; s < n; s += step, ++used)
    for (std::size_t d = 0; d < du; ++d) m[d] += db.feature_row(s)[d];
  for (double& v : m) v /= used;
  std::vector<double> x(du);
  for (int s = 0; s < n; s += step) {
    for (std::size_t d = 0; d < du; ++d) x[d] = db.feature_row(s)[d] - m[d];
    for (std::size_t i = 0; i < du; ++i)
      for (std::size_t j = i; j < du; ++j) cov[i * du + j] += x[i] * x[j];
  }
  for (std::size_t i = 0; i < du; ++i)
    for (std::size_t j = i; j < du; ++j) cov[j * du + i] = cov[i * du + j] /= used;
  // Cyclic Jacobi rotations: v accumulates the eigenvectors (columns).
  std::vector<double> v(du * du, 0.0);
  for (std::size_t i = 0; i < du; ++i) v[i * du + i] = 1.0;
  for (int sweep = 0; sweep < 30; ++sweep) {
    double off = 0.0;
    for (std::size_t i = 0; i < du; ++i)
      for (std::size_t j = i + 1; j < du; ++j) off += cov[i * du + j] * cov[i * du + j];
    if (off < 1e-22) break;
    for (std::size_t p = 0; p < du; ++p) {
      for (std::size_t q = p + 1; q < du; ++q) {
        const double apq = cov[p * du + q];
        if (std::fabs(apq) < 1e-300) continue;
        const double theta = (cov[q * du + q] - cov[p * du + p]) / (2.0 * apq);
        const double t = (theta >= 0 ? 1.0 : -1.0) / (std::fabs(theta) + std::sqrt(theta * theta + 1.0));
        const double c = 1.0 / std::sqrt(t * t + 1.0), s = t * c;
        for (std::size_t k = 0; k < du; ++k) {  // columns p, q
          const double akp = cov[k * du + p], akq = cov[k * du + q];
          cov[k * du + p] = c * akp - s * akq;
          cov[k * du + q] = s * akp + c * akq;
        }
        for (std::size_t k = 0; k < du; ++k) {  // rows p, q
          const double apk = cov[p * du + k], aqk = cov[q * du + k];
          cov[p * du + k] = c * apk - s * aqk;
          cov[q * du + k] = s * apk + c * aqk;
        }
        for (std::size_t k = 0; k < du; ++k) {
          const double vkp = v[k * du + p], vkq = v[k * du + q];
          v[k * du + p] = c * vkp - s * vkq;
          v[k * du + q] = s * vkp + c * vkq;
        }
      }
    }
  }
  std::vector<std::size_t> order(du);
  for (std::size_t i = 0; i < du; ++i) order[i] = i;
  std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return cov[a * du + a] > cov[b * du + b]; });
  for (std::size_t d = 0; d < du; ++d) mean[d] = static_cast<float>(m[d]);
  for (int a = 0; a < count; ++a)
    for (std::size_t d = 0; d < du; ++d)
      axes[static_cast<std::size_t>(a) * du + d] = static_cast<float>(v[d * du + order[static_cast<std::size_t>(a)]]);
}

/// The query row with zero-weight dimensions replaced by the database mean: the
/// point FLANN's unweighted metric should look around.
inline void filled_target(const SearchQuery& q, const RowProjection& p, float* out) noexcept {
  for (int d = 0; d < p.dim; ++d) out[d] = q.weight[d] > 0.f ? q.target[d] : p.mean[static_cast<std::size_t>(d)];
}

inline constexpr int kMaxFeatureFloats = 9 * kMaxJoints;

}  // namespace detail

/// FLANN over the full rows; exact (KDTreeSingleIndex, eps 0) or approximate
/// (4 randomized kd-trees, 256 checks) in FLANN's L2, then re-ranked with Eq. 1.
template <bool Exact>
class FlannKdTreeSearch {
 public:
  static constexpr int kCandidates = 32;

  explicit FlannKdTreeSearch(const PoseDatabase& db) : db_(&db), mean_(db, 1) {
    if (db.sample_count() == 0) return;
    flann::Matrix<float> rows(const_cast<float*>(db.features()), static_cast<std::size_t>(db.sample_count()),
                              static_cast<std::size_t>(db.feature_dimension()), sizeof(float) * static_cast<std::size_t>(db.feature_stride()));
    if (Exact) {
      index_ = std::make_unique<flann::Index<flann::L2<float>>>(rows, flann::KDTreeSingleIndexParams(16, false));
    } else {
      index_ = std::make_unique<flann::Index<flann::L2<float>>>(rows, flann::KDTreeIndexParams(4));
    }
    index_->buildIndex();
  }
  FlannKdTreeSearch(const FlannKdTreeSearch&) = delete;
  FlannKdTreeSearch& operator=(const FlannKdTreeSearch&) = delete;

  const char* name() const noexcept { return Exact ? "flann_kdtree_single" : "flann_kdtree_randomized"; }
  std::size_t memory_bytes() const noexcept { return index_ ? index_->usedMemory() : 0; }

  void search(const SearchQuery& q, TopK& out) const noexcept {
    out.reset(q.top_k);
    if (!index_) return;
    detail::evaluate_hints(*db_, q, out);
    float t[detail::kMaxFeatureFloats];
    detail::filled_target(q, mean_, t);
    std::size_t idx[kCandidates];
    float dist[kCandidates];
    flann::Matrix<float> qm(t, 1, static_cast<std::size_t>(mean_.dim));
    flann::Matrix<std::size_t> im(idx, 1, kCandidates);
    flann::Matrix<float> dm(dist, 1, kCandidates);
    const std::size_t k = std::min<std::size_t>(kCandidates, static_cast<std::size_t>(db_->sample_count()));
    index_->knnSearch(qm, im, dm, k, Exact ? flann::SearchParams(flann::FLANN_CHECKS_UNLIMITED, 0.f) : flann::SearchParams(256));
    for (std::size_t i = 0; i < k; ++i) {
      const int s = static_cast<int>(idx[i]);
      if (q.stats) ++q.stats->rows;
      out.offer(detail::weighted_distance(db_->feature_row(s), q.target, q.weight, db_->feature_stride(), out.bound()), s);
    }
  }

 private:
  const PoseDatabase* db_;
  detail::RowProjection mean_;  // only its mean is used (1 axis)
  std::unique_ptr<flann::Index<flann::L2<float>>> index_;
};

/// Candidates from a 16-dimensional PCA projection (FLANN KDTreeSingleIndex, exact in
/// the projection), re-ranked exactly with Eq. 1. Approximate.
class FlannCandidateSearch {
 public:
  static constexpr int kAxes = 16;
  static constexpr int kCandidates = 64;

  explicit FlannCandidateSearch(const PoseDatabase& db) : db_(&db), projection_(db, kAxes) {
    const int n = db.sample_count();
    if (n == 0) return;
    const auto a = static_cast<std::size_t>(projection_.count);
    projected_.resize(static_cast<std::size_t>(n) * a);
    for (int s = 0; s < n; ++s) projection_.project(db.feature_row(s), projected_.data() + static_cast<std::size_t>(s) * a);
    flann::Matrix<float> rows(projected_.data(), static_cast<std::size_t>(n), a);
    index_ = std::make_unique<flann::Index<flann::L2<float>>>(rows, flann::KDTreeSingleIndexParams(16, false));
    index_->buildIndex();
  }
  FlannCandidateSearch(const FlannCandidateSearch&) = delete;
  FlannCandidateSearch& operator=(const FlannCandidateSearch&) = delete;

  const char* name() const noexcept { return "flann_pca16_kdtree_single"; }
  std::size_t memory_bytes() const noexcept {
    return (index_ ? index_->usedMemory() : 0) + projected_.capacity() * sizeof(float) + projection_.axes.capacity() * sizeof(float);
  }

  /// Up to `max` candidate samples for q (FLANN's nearest in the projection).
  int candidates(const SearchQuery& q, int* samples, int max) const noexcept {
    if (!index_) return 0;
    float t[detail::kMaxFeatureFloats];
    float p[kAxes];
    detail::filled_target(q, projection_, t);
    projection_.project(t, p);
    std::size_t idx[kCandidates];
    float dist[kCandidates];
    const std::size_t k = std::min<std::size_t>(static_cast<std::size_t>(std::min(max, kCandidates)),
                                                static_cast<std::size_t>(db_->sample_count()));
    flann::Matrix<float> qm(p, 1, static_cast<std::size_t>(projection_.count));
    flann::Matrix<std::size_t> im(idx, 1, k);
    flann::Matrix<float> dm(dist, 1, k);
    index_->knnSearch(qm, im, dm, k, flann::SearchParams(flann::FLANN_CHECKS_UNLIMITED, 0.f));
    for (std::size_t i = 0; i < k; ++i) samples[i] = static_cast<int>(idx[i]);
    return static_cast<int>(k);
  }

  void search(const SearchQuery& q, TopK& out) const noexcept {
    out.reset(q.top_k);
    detail::evaluate_hints(*db_, q, out);
    int c[kCandidates];
    const int k = candidates(q, c, kCandidates);
    for (int i = 0; i < k; ++i) {
      if (q.stats) ++q.stats->rows;
      out.offer(detail::weighted_distance(db_->feature_row(c[i]), q.target, q.weight, db_->feature_stride(), out.bound()), c[i]);
    }
  }

 private:
  const PoseDatabase* db_;
  detail::RowProjection projection_;
  std::vector<float> projected_;
  std::unique_ptr<flann::Index<flann::L2<float>>> index_;
};

/// Exact: FLANN candidates from the PCA projection seed the default box-tree search
/// at a cold start (no warm-start hints); with hints it is the default search.
class FlannSeededBoxTreeSearch {
 public:
  static constexpr int kSeeds = 8;

  explicit FlannSeededBoxTreeSearch(const PoseDatabase& db) : tree_(db), candidates_(db) {}
  FlannSeededBoxTreeSearch(const FlannSeededBoxTreeSearch&) = delete;
  FlannSeededBoxTreeSearch& operator=(const FlannSeededBoxTreeSearch&) = delete;

  const char* name() const noexcept { return "flann_seeded_box_tree"; }
  std::size_t memory_bytes() const noexcept { return tree_.memory_bytes() + candidates_.memory_bytes(); }

  void search(const SearchQuery& q, TopK& out) const noexcept {
    if (q.hint_count > 0) {
      tree_.search(q, out);
      return;
    }
    int seeds[kSeeds];
    SearchQuery seeded = q;
    seeded.hints = seeds;
    seeded.hint_count = candidates_.candidates(q, seeds, kSeeds);
    tree_.search(seeded, out);
  }

 private:
  BoxTreeSearch tree_;
  FlannCandidateSearch candidates_;
};

}  // namespace posegraft
