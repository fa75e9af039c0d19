// posegraft/setup/pose_database.hpp -- the sample poses Q of Eq. 1: rotations, feature
// rows, provenance, successor links, and a binary cache.
//
// Layout (Motion Matching style, one contiguous row per sample, frame-major):
//   * rotations: sample_count x joint_count local rotations (glm::quat), the root's
//     with the heading removed (see RootHandling);
//   * feature rows: sample_count x feature_stride() floats. Each FEATURE joint
//     contributes 9 floats, the entries of its local rotation matrix R (column
//     major); rows are zero-padded to a multiple of 8 floats so that every row starts
//     on a 32-byte boundary of the (aligned) block and kernels need no tail loop.
//
// Why rotation matrices: the feature of q must not depend on the quaternion sign
// (R is quadratic in q, so R(q) = R(-q)) and the squared Euclidean distance must
// grow with the geodesic angle theta between two rotations:
//     ||R1 - R2||_F^2 = 2 tr(I - R1^T R2) = 4 (1 - cos theta) = 8 sin^2(theta/2),
// strictly increasing on [0, pi]. The weighted sum over joints of Eq. 1 then is a
// plain weighted Euclidean distance between rows, which is what makes bounding
// boxes and exact pruning possible. (A quaternion with min(|a-b|, |a+b|) is not a
// Euclidean embedding; the 6-float "two columns" form depends on the rotation axis.)
// No per-dimension normalisation: all entries share one scale and the per-joint
// weights of Eq. 1 are the caller's (ReplacementWeights), not ours to change.
//
// Constant joints: a joint whose local rotation varies by less than
// DatabaseOptions::constant_joint_tolerance_rad over the whole database (sensor leaf
// joints such as HandTip, Thumb, Foot, Head; a Kinect hand rigid to its wrist in
// CMU data) is stored as ONE rotation (snapped in every sample) and left out of the
// rows: its Eq. 1 term is the same for every sample, so searches add it as a
// constant. For Kinect v2 this leaves 16 feature joints = 144 floats per row.
//
// Root: the heading (rotation about world +Y) is always removed, because a
// replacement must not depend on where the user faces. RootHandling::keep_tilt
// (default) keeps pitch and roll (a body lying, bending or leaning is a different
// pose); remove_tilt drops the whole root rotation from matching. The measurement
// behind the default is in docs/database.md.
//
// Cache file (save/load), format version 2, little-endian, IEEE-754 binary32/64.
// A 128-byte header, then sections, each starting on a 64-byte boundary (zero bytes
// in between), so that a loaded database can use the file's pages directly:
//   header   0  char[8] magic "PGPOSEDB"      8  u32 format version (2)
//           12  u32 byte-order mark 0x01020304 (reads 0x04030201 on a swapped host)
//           16  u32 joint_count (1..kMaxJoints)  20  u32 clip_count
//           24  u64 sample_count (< 2^31)
//           32  u32 feature_stride              36  u32 feature_joint_count
//           40  u64 meta_bytes (at most 64 MiB) 48  u64 file_bytes (whole file)
//           56  7 x u64 reserved (0)
//          112  u64 payload checksum (bytes 128 .. end, detail::Checksum64)
//          120  u64 header checksum (bytes 0 .. 119)
//   M  at 128: options, skeleton (name; per joint: name, parent, offset, mirror
//              name, end site, source index), clip names, feature joints in
//              block order (u8 joint index each, feature_joint_count of them);
//              strings are u32 length + bytes
//   R  rotations, sample-major, (x, y, z, w) floats per joint
//   F  feature rows, sample_count x feature_stride floats
//   P  provenance, per sample i32 clip, i32 frame, i32 flags (bit 0 = mirrored)
//   S  successors, per sample i32
// Every size is checked against limits and against the file size before anything
// is allocated; a wrong magic, version or byte order, a truncated or
// over-long file, a checksum mismatch or inconsistent content (successor or clip
// index out of range, non-unit rotation, feature-joint list, a feature row that is
// not exactly the features of its rotations) throws posegraft::Error
// naming the file and the problem. load() copies the whole file into one read-only
// block of memory (anonymous pages, pre-faulted with MAP_POPULATE on Linux) and the
// database reads rotations and rows from that copy: nothing a loaded database does
// depends on the file afterwards (a file mapping died of SIGBUS on the per-frame path
// when the file was truncated under a running stream). Cost: ~0.3 s per GB for the
// copy on top of the checks (docs/benchmarks.md#loading).
//
// Thread safety: a const PoseDatabase may be read by any number of threads. build,
// load and assignment are setup-time operations and not safe against readers.
#pragma once

#include "posegraft/config.hpp"
#include "posegraft/core/math.hpp"
#include "posegraft/core/motion.hpp"
#include "posegraft/core/pose.hpp"
#include "posegraft/core/skeleton.hpp"
#include "posegraft/detail/atomic_file.hpp"
#include "posegraft/error.hpp"

#include <glm/glm.hpp>
#include <glm/gtc/quaternion.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <limits>
#include <memory>
#include <new>
#include <string>
#include <utility>
#include <vector>

#if defined(__unix__) || defined(__APPLE__)
#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>
#endif

namespace posegraft {

/// What happens to the root rotation in the database (the heading is always removed).
enum class RootHandling : std::uint8_t {
  keep_tilt = 0,    ///< pitch and roll kept: the root is matched like any joint
  remove_tilt = 1,  ///< whole root rotation dropped (identity in every sample)
};

struct DatabaseOptions {
  /// Samples per second after resampling (slerp); 0 keeps each motion's own rate
  /// (the built database's options() then say that rate when every motion has the same
  /// one, else 0: no common rate). 30 Hz is the Kinect/NiTE frame rate the pipeline runs at.
  double frame_rate_hz = 30.0;
  /// Add the left/right mirror image of every clip (Skeleton::mirror pairs).
  bool mirror = true;
  RootHandling root = RootHandling::keep_tilt;
  /// Frames dropped at the start of every motion before resampling: frame 0 of every
  /// CMU file is a synthetic T-pose added by the BVH conversion (SOURCES.md).
  int skip_leading_frames = 1;
  /// Joints varying less than this over the database are constant (see above). 1e-3
  /// rad = 0.06 deg: float noise of retargeting is ~1e-6 rad, real motion far more.
  float constant_joint_tolerance_rad = 1e-3f;
};

/// Where a sample came from: clip (input motion index), frame of that motion (before
/// resampling, leading frames included), and whether it is the mirror image.
struct SampleSource {
  int clip = -1;
  int frame = -1;
  bool mirrored = false;
};

namespace detail {
/// Allocator giving 64-byte aligned blocks (feature rows, search index rows).
template <class T>
struct AlignedAllocator {
  using value_type = T;
  AlignedAllocator() noexcept = default;
  template <class U>
  AlignedAllocator(const AlignedAllocator<U>&) noexcept {}
  T* allocate(std::size_t n) {
    if (n > std::numeric_limits<std::size_t>::max() / sizeof(T)) throw std::bad_alloc();
    return static_cast<T*>(::operator new(n * sizeof(T), std::align_val_t(64)));
  }
  void deallocate(T* p, std::size_t) noexcept { ::operator delete(p, std::align_val_t(64)); }
  template <class U>
  bool operator==(const AlignedAllocator<U>&) const noexcept { return true; }
  template <class U>
  bool operator!=(const AlignedAllocator<U>&) const noexcept { return false; }
};
template <class T>
using aligned_vector = std::vector<T, AlignedAllocator<T>>;

std::uint64_t checksum64(const void* data, std::size_t bytes, std::uint64_t seed) noexcept;

/// A whole file copied into memory, read-only, 64-byte aligned (on POSIX anonymous
/// pages from mmap, else one aligned buffer). Never a
/// mapping of the file itself. Throws posegraft::Error when it cannot.
class FileCopy {
 public:
  explicit FileCopy(const std::string& path);
  ~FileCopy();
  FileCopy(const FileCopy&) = delete;
  FileCopy& operator=(const FileCopy&) = delete;
  const unsigned char* data() const noexcept { return data_; }
  std::size_t size() const noexcept { return size_; }

 private:
  const unsigned char* data_ = nullptr;
  std::size_t size_ = 0;
  bool anonymous_pages_ = false;  // from mmap (POSIX), else operator new
};
}  // namespace detail

class PoseDatabase {
 public:
  /// Floats per joint in a feature row.
  static constexpr int kFeatureFloatsPerJoint = 9;

  PoseDatabase() = default;

  /// Samples from `motions`, which must all be of `skeleton` (same joint names and
  /// order; retarget() other rigs first). Leading frames are skipped, then each motion
  /// is resampled, then mirrored when asked. Throws posegraft::Error for a motion of
  /// another skeleton, a motion too short to give a sample, or a non-finite rotation.
  static PoseDatabase build(const Skeleton& skeleton, const std::vector<Motion>& motions,
                            const DatabaseOptions& options = {});

  /// A database from prepared samples (the benchmark's synthetic scale-up, tests):
  /// `rotations` sample-major (sample_count x joint_count), root already
  /// heading-free; successors -1 or a valid sample index. Throws posegraft::Error on
  /// inconsistent sizes or values.
  static PoseDatabase from_samples(const Skeleton& skeleton, std::vector<glm::quat> rotations,
                                   std::vector<SampleSource> sources, std::vector<int> successors,
                                   std::vector<std::string> clip_names, const DatabaseOptions& options = {});

  /// Reads a cache written by save(). Throws posegraft::Error (see header comment).
  static PoseDatabase load(const std::string& cache_path);
  /// Writes the cache atomically: a temporary file of its own in the same folder
  /// (O_EXCL, random name), renamed over `cache_path`; concurrent saves and loads of
  /// one path are safe (each load sees one complete file). Throws posegraft::Error
  /// (disk full, `cache_path` a directory or device, ...); the temporary is removed then.
  void save(const std::string& cache_path) const;

  const Skeleton& skeleton() const noexcept { return skeleton_; }
  const DatabaseOptions& options() const noexcept { return options_; }
  int joint_count() const noexcept { return skeleton_.joint_count(); }
  int sample_count() const noexcept { return sample_count_; }

  /// joint_count() local rotations of `sample` (root: heading removed).
  const glm::quat* sample_rotations(int sample) const noexcept {
    return rot_ + static_cast<std::size_t>(sample) * static_cast<std::size_t>(joint_count());
  }
  /// Next sample of the same clip (same mirror flag), -1 at a clip end.
  int successor(int sample) const noexcept { return next_[static_cast<std::size_t>(sample)]; }
  /// Per joint, the `quantile` (0..1) of its angular speed in the database's own motion
  /// (rad/s), each speed over `baseline_s` (at least one sample step) along the successor
  /// links, so that sampling noise does not grow with the rate. All zeros when the
  /// database has no common sample rate (options().frame_rate_hz == 0). Setup time:
  /// one pass per joint over the samples, sample_count floats of scratch.
  std::array<float, kMaxJoints> joint_speed_quantiles(double quantile, double baseline_s) const;
  SampleSource source(int sample) const noexcept {
    const std::int32_t* p = prov_ + 3 * static_cast<std::size_t>(sample);
    SampleSource s;
    s.clip = p[0];
    s.frame = p[1];
    s.mirrored = (p[2] & 1) != 0;
    return s;
  }
  int clip_count() const noexcept { return static_cast<int>(clip_names_.size()); }
  /// Motion::source of the clip (file path), for provenance.
  const std::string& clip_name(int clip) const { return clip_names_[static_cast<std::size_t>(clip)]; }

  /// Floats per feature row (multiple of 8, >= feature_dimension()).
  int feature_stride() const noexcept { return stride_; }
  /// Used floats per row: 9 * feature_joint_count(); the rest is zero padding.
  int feature_dimension() const noexcept { return kFeatureFloatsPerJoint * static_cast<int>(feature_joints_.size()); }
  int feature_joint_count() const noexcept { return static_cast<int>(feature_joints_.size()); }
  /// Joint of feature block b (floats 9b .. 9b+8 of a row).
  int feature_joint(int block) const noexcept { return feature_joints_[static_cast<std::size_t>(block)]; }
  /// Feature block of joint j, -1 for a constant joint.
  int feature_block(int joint) const noexcept { return joint_block_[static_cast<std::size_t>(joint)]; }
  /// The rotation every sample has at a constant joint.
  const glm::quat& constant_rotation(int joint) const noexcept {
    return constant_rotation_[static_cast<std::size_t>(joint)];
  }
  const float* feature_row(int sample) const noexcept {
    return feat_ + static_cast<std::size_t>(sample) * static_cast<std::size_t>(stride_);
  }
  /// All rows, sample_count() x feature_stride() floats, 64-byte aligned.
  const float* features() const noexcept { return feat_; }

  /// The 9-float feature of rotation q (matrix entries, column major). Sign-invariant.
  static void rotation_feature(const glm::quat& q, float out[9]) noexcept;
  /// The root rotation as the database stores it (heading removed; per RootHandling).
  static glm::quat database_root(const glm::quat& root_rotation, RootHandling root) noexcept;
  /// A pose's local rotation of `joint` in the form the rows are made of: normalised, and
  /// for the root (joint 0) heading-free per options().root. Queries build their targets
  /// from it (ReplacementSolver, StreamHistory).
  glm::quat stored_rotation(const glm::quat& q, int joint) const noexcept {
    const glm::quat u = math::normalize_or_identity(q);
    return joint == 0 ? database_root(u, options_.root) : u;
  }
  /// The rotation about world +Y (heading) of a root rotation: root = heading * rest.
  static glm::quat heading(const glm::quat& root_rotation) noexcept;

  /// Bytes held: owned arrays, or the copy of the cache file (mapped_bytes()).
  std::size_t memory_bytes() const noexcept;
  /// Bytes of the in-memory copy of the cache file this database reads from (0 when
  /// built in memory). The name is historical: the file is no longer mapped.
  std::size_t mapped_bytes() const noexcept;

  PoseDatabase(const PoseDatabase& other) { *this = other; }
  PoseDatabase(PoseDatabase&& other) noexcept { *this = std::move(other); }
  PoseDatabase& operator=(const PoseDatabase& other);
  PoseDatabase& operator=(PoseDatabase&& other) noexcept;

 private:
  void finish(const std::string& where);  // validation, constant joints, feature rows
  void bind_owned() noexcept;             // point the views at the owned arrays
  void validate_links(const std::string& where, bool check_rotations = true) const;

  Skeleton skeleton_;
  DatabaseOptions options_;
  int sample_count_ = 0;
  int stride_ = 0;
  std::vector<std::string> clip_names_;
  std::vector<int> feature_joints_;
  std::vector<int> joint_block_;
  std::vector<glm::quat> constant_rotation_;
  // Per-sample arrays: owned (built) or inside the copy of the cache file (loaded).
  std::vector<glm::quat> own_rotations_;
  std::vector<std::int32_t> own_provenance_;  // 3 per sample: clip, frame, flags
  std::vector<int> own_successors_;
  detail::aligned_vector<float> own_features_;
  std::shared_ptr<const detail::FileCopy> file_;
  const glm::quat* rot_ = nullptr;
  const std::int32_t* prov_ = nullptr;
  const int* next_ = nullptr;
  const float* feat_ = nullptr;
};

// ---------------------------------------------------------------------------
// Implementation
// ---------------------------------------------------------------------------

namespace detail {

inline std::uint64_t rotl64(std::uint64_t x, int r) noexcept { return (x << r) | (x >> (64 - r)); }

inline std::uint64_t load_u64_le(const unsigned char* p) noexcept {
  std::uint64_t v = 0;
  for (int i = 7; i >= 0; --i) v = (v << 8) | p[i];
  return v;
}

/// Streaming 64-bit checksum: four independent lanes over 8-byte little-endian words
/// (fast enough for a 1 GB cache in a fraction of a second). Each step
/// lane = rotl((lane ^ word) * K, 31) is a bijection of the lane for a fixed word and
/// of the word for a fixed lane, and the final fold is a bijection of each lane for
/// fixed others, so a change confined to one 8-byte word is always detected; other
/// damage is missed with probability about 2^-64. Not a cryptographic hash. The
/// result does not depend on how the input is split into update() calls.
class Checksum64 {
 public:
  explicit Checksum64(std::uint64_t seed) noexcept : lane_{seed ^ k1, seed ^ k2, seed ^ k3, seed + k1 + k2} {}
  void update(const void* data, std::size_t bytes) noexcept {
    const auto* p = static_cast<const unsigned char*>(data);
    total_ += bytes;
    if (buffered_ > 0) {
      const std::size_t take = std::min(bytes, 32 - buffered_);
      std::memcpy(buffer_ + buffered_, p, take);
      buffered_ += take;
      p += take;
      bytes -= take;
      if (buffered_ < 32) return;
      block(buffer_);
      buffered_ = 0;
    }
    for (; bytes >= 32; bytes -= 32, p += 32) block(p);
    std::memcpy(buffer_, p, bytes);
    buffered_ = bytes;
  }
  std::uint64_t finish() const noexcept {
    std::uint64_t lane[4] = {lane_[0], lane_[1], lane_[2], lane_[3]};
    // Tail: the remaining bytes as zero-padded words; the length is folded in below.
    for (std::size_t i = 0, l = 0; i < buffered_; i += 8, l = (l + 1) & 3) {
      unsigned char w[8] = {0, 0, 0, 0, 0, 0, 0, 0};
      std::memcpy(w, buffer_ + i, std::min<std::size_t>(8, buffered_ - i));
      lane[l] = rotl64((lane[l] ^ load_u64_le(w)) * k1, 31);
    }
    std::uint64_t h = static_cast<std::uint64_t>(total_) * k3;
    for (int m = 0; m < 4; ++m) h = rotl64((h ^ lane[m]) * k2, 27) + k1;
    h ^= h >> 33;
    h *= k2;
    h ^= h >> 29;
    return h;
  }

 private:
  static constexpr std::uint64_t k1 = 0x9E3779B97F4A7C15ull, k2 = 0xC2B2AE3D27D4EB4Full, k3 = 0x165667B19E3779F9ull;
  void block(const unsigned char* p) noexcept {
    for (int l = 0; l < 4; ++l) lane_[l] = rotl64((lane_[l] ^ load_u64_le(p + 8 * l)) * k1, 31);
  }
  std::uint64_t lane_[4];
  unsigned char buffer_[32] = {};
  std::size_t buffered_ = 0;
  std::uint64_t total_ = 0;
};

inline std::uint64_t checksum64(const void* data, std::size_t bytes, std::uint64_t seed) noexcept {
  Checksum64 c(seed);
  c.update(data, bytes);
  return c.finish();
}

inline bool host_is_little_endian() noexcept {
  const std::uint32_t probe = 0x01020304u;
  unsigned char c[4];
  std::memcpy(c, &probe, 4);
  return c[0] == 0x04;
}

/// True when glm::quat is laid out x, y, z, w in memory (GLM's default).
inline bool quat_memory_is_xyzw() noexcept {
  const glm::quat q = math::quat_wxyz(4.f, 1.f, 2.f, 3.f);
  float f[4];
  std::memcpy(f, &q, sizeof f);
  return f[0] == 1.f && f[1] == 2.f && f[2] == 3.f && f[3] == 4.f;
}

/// Bounded reader over section M; every overrun is an Error.
class MetaReader {
 public:
  MetaReader(const unsigned char* bytes, std::size_t size, const std::string& file) : b_(bytes), size_(size), file_(file) {}
  void raw(void* out, std::size_t n) {
    if (n > size_ - pos_) throw Error(file_, 0, "pose database cache: metadata section ends early (damaged file)");
    std::memcpy(out, b_ + pos_, n);
    pos_ += n;
  }
  std::uint32_t u32() { return get<std::uint32_t>(); }
  std::int32_t i32() { return get<std::int32_t>(); }
  float f32() { return get<float>(); }
  double f64() { return get<double>(); }
  std::uint8_t u8() { return get<std::uint8_t>(); }
  std::string str() {
    const std::uint32_t n = u32();
    if (n > size_ - pos_) throw Error(file_, 0, "pose database cache: string length beyond the metadata section");
    std::string s(reinterpret_cast<const char*>(b_ + pos_), n);
    pos_ += n;
    return s;
  }
  bool at_end() const noexcept { return pos_ == size_; }

 private:
  template <class T>
  T get() {
    T v;
    raw(&v, sizeof v);
    return v;
  }
  const unsigned char* b_;
  std::size_t size_;
  std::string file_;
  std::size_t pos_ = 0;
};

struct MetaWriter {
  std::vector<unsigned char> b;
  void raw(const void* p, std::size_t n) {
    const auto* c = static_cast<const unsigned char*>(p);
    b.insert(b.end(), c, c + n);
  }
  void u32(std::uint32_t v) { raw(&v, 4); }
  void i32(std::int32_t v) { raw(&v, 4); }
  void f32(float v) { raw(&v, 4); }
  void f64(double v) { raw(&v, 8); }
  void u8(std::uint8_t v) { raw(&v, 1); }
  void str(const std::string& s) {
    u32(static_cast<std::uint32_t>(s.size()));
    raw(s.data(), s.size());
  }
};

constexpr char kCacheMagic[8] = {'P', 'G', 'P', 'O', 'S', 'E', 'D', 'B'};
constexpr std::uint32_t kCacheVersion = 2;  // 2: feature joints stored as a list in block order
constexpr std::uint32_t kByteOrderMark = 0x01020304u;
constexpr std::size_t kCacheHeaderBytes = 128;
constexpr std::uint64_t kMaxMetaBytes = 64ull << 20;

struct CacheHeader {
  char magic[8];
  std::uint32_t version, byte_order, joint_count, clip_count;
  std::uint64_t sample_count;
  std::uint32_t feature_stride, feature_joint_count;
  std::uint64_t meta_bytes, file_bytes;
  std::uint64_t reserved[7];
  std::uint64_t payload_checksum, header_checksum;
};
static_assert(sizeof(CacheHeader) == kCacheHeaderBytes, "cache header must be 128 bytes without padding");

inline std::uint64_t align64(std::uint64_t x) noexcept { return (x + 63) & ~std::uint64_t(63); }

/// Section offsets implied by the header counts (all fit in 64 bits for the
/// limits checked before this is called).
struct CacheLayout {
  std::uint64_t meta, rotations, features, provenance, successors, end;
  static CacheLayout of(const CacheHeader& h) noexcept {
    CacheLayout l;
    l.meta = kCacheHeaderBytes;
    l.rotations = align64(l.meta + h.meta_bytes);
    l.features = align64(l.rotations + h.sample_count * h.joint_count * 16);
    l.provenance = align64(l.features + h.sample_count * h.feature_stride * 4);
    l.successors = align64(l.provenance + h.sample_count * 12);
    l.end = l.successors + h.sample_count * 4;
    return l;
  }
};

}  // namespace detail

inline void PoseDatabase::rotation_feature(const glm::quat& q, float out[9]) noexcept {
  const float w = q.w, x = q.x, y = q.y, z = q.z;
  // Column-major entries of R(q); every entry is quadratic in q, hence sign-invariant.
  out[0] = 1.f - 2.f * (y * y + z * z);
  out[1] = 2.f * (x * y + w * z);
  out[2] = 2.f * (x * z - w * y);
  out[3] = 2.f * (x * y - w * z);
  out[4] = 1.f - 2.f * (x * x + z * z);
  out[5] = 2.f * (y * z + w * x);
  out[6] = 2.f * (x * z + w * y);
  out[7] = 2.f * (y * z - w * x);
  out[8] = 1.f - 2.f * (x * x + y * y);
}

inline glm::quat PoseDatabase::heading(const glm::quat& root_rotation) noexcept {
  // The twist about +Y is the same whether the heading is applied on the left or the
  // right (see swing_twist), and root = heading * rest with heading about world +Y.
  return math::canonical(math::swing_twist(root_rotation, glm::vec3(0.f, 1.f, 0.f)).twist);
}

inline glm::quat PoseDatabase::database_root(const glm::quat& root_rotation, RootHandling root) noexcept {
  if (root == RootHandling::remove_tilt) return math::identity();
  return math::canonical(math::normalize_or_identity(glm::conjugate(heading(root_rotation)) * root_rotation));
}

inline PoseDatabase PoseDatabase::build(const Skeleton& skeleton, const std::vector<Motion>& motions,
                                        const DatabaseOptions& options) {
  const int n = skeleton.joint_count();
  if (n == 0) throw Error("", 0, "PoseDatabase::build: empty skeleton");
  if (options.skip_leading_frames < 0) throw Error("", 0, "PoseDatabase::build: skip_leading_frames must be >= 0");
  if (!(options.frame_rate_hz >= 0.0) || !std::isfinite(options.frame_rate_hz))
    throw Error("", 0, "PoseDatabase::build: frame_rate_hz must be >= 0 (0 = keep)");
  std::vector<glm::quat> rotations;
  std::vector<SampleSource> sources;
  std::vector<int> successors;
  std::vector<std::string> names;
  for (std::size_t c = 0; c < motions.size(); ++c) {
    const Motion& m = motions[c];
    const std::string where = m.source.empty() ? "motion " + std::to_string(c) : m.source;
    bool same = m.skeleton.joint_count() == n;
    for (int j = 0; same && j < n; ++j) same = m.skeleton.joint_name(j) == skeleton.joint_name(j) && m.skeleton.parent(j) == skeleton.parent(j);
    if (!same)
      throw Error(where, 0, "PoseDatabase::build: motion skeleton '" + m.skeleton.name() + "' is not the database skeleton '" +
                                skeleton.name() + "' (retarget it first)");
    if (m.frame_count() <= options.skip_leading_frames)
      throw Error(where, 0, "PoseDatabase::build: motion has " + std::to_string(m.frame_count()) + " frames, nothing left after skipping " +
                                std::to_string(options.skip_leading_frames));
    Motion trimmed;
    trimmed.skeleton = m.skeleton;
    trimmed.frame_time_s = m.frame_time_s;
    trimmed.source = m.source;
    trimmed.frames.assign(m.frames.begin() + options.skip_leading_frames, m.frames.end());
    const Motion sampled = options.frame_rate_hz > 0.0 ? resample(trimmed, options.frame_rate_hz) : trimmed;
    const double step = options.frame_rate_hz > 0.0 && m.frame_time_s > 0.0 ? (1.0 / options.frame_rate_hz) / m.frame_time_s : 1.0;
    names.push_back(m.source);
    for (int mirrored = 0; mirrored <= (options.mirror ? 1 : 0); ++mirrored) {
      const int first = static_cast<int>(sources.size());
      for (int f = 0; f < sampled.frame_count(); ++f) {
        Pose p = sampled.frames[static_cast<std::size_t>(f)];
        if (p.joint_count != n) throw Error(where, 0, "PoseDatabase::build: frame " + std::to_string(f) + " has the wrong joint count");
        if (mirrored) p = mirror_pose(skeleton, p);
        for (int j = 0; j < n; ++j) {
          const glm::quat& q = p.local_rotations[static_cast<std::size_t>(j)];
          if (!math::is_unit(q, 1e-2f))
            throw Error(where, 0, "PoseDatabase::build: frame " + std::to_string(f) + " joint '" + skeleton.joint_name(j) +
                                      "' has a non-unit or non-finite rotation");
          const glm::quat u = math::normalize_or_identity(q);
          rotations.push_back(j == 0 ? database_root(u, options.root) : math::canonical(u));
        }
        SampleSource s;
        s.clip = static_cast<int>(c);
        s.frame = options.skip_leading_frames + static_cast<int>(std::lround(f * step));
        s.mirrored = mirrored != 0;
        sources.push_back(s);
        successors.push_back(-1);
      }
      for (int s = first; s + 1 < static_cast<int>(sources.size()); ++s) successors[static_cast<std::size_t>(s)] = s + 1;
    }
  }
  DatabaseOptions kept = options;  // with frame_rate_hz 0: the motions' common rate, if any
  if (kept.frame_rate_hz == 0.0 && !motions.empty()) {
    const double dt = motions.front().frame_time_s;
    const bool common = dt > 0.0 && std::isfinite(dt) &&
                        std::all_of(motions.begin(), motions.end(), [dt](const Motion& m) { return m.frame_time_s == dt; });
    if (common) kept.frame_rate_hz = 1.0 / dt;
  }
  return from_samples(skeleton, std::move(rotations), std::move(sources), std::move(successors), std::move(names), kept);
}

inline std::array<float, kMaxJoints> PoseDatabase::joint_speed_quantiles(double quantile, double baseline_s) const {
  std::array<float, kMaxJoints> out{};
  const double rate = options_.frame_rate_hz;
  if (!(rate > 0.0) || sample_count_ == 0 || !(quantile >= 0.0 && quantile <= 1.0)) return out;
  const int steps = std::max(1, static_cast<int>(std::lround((std::isfinite(baseline_s) ? baseline_s : 0.0) * rate)));
  const float span = static_cast<float>(steps / rate);
  // the sample `steps` successor links on, -1 where the clip ends first
  std::vector<int> ahead(static_cast<std::size_t>(sample_count_));
  for (int i = 0; i < sample_count_; ++i) {
    int k = i;
    for (int n = 0; n < steps && k >= 0; ++n) k = successor(k);
    ahead[static_cast<std::size_t>(i)] = k;
  }
  std::vector<float> speed;
  speed.reserve(static_cast<std::size_t>(sample_count_));
  for (int j = 0; j < joint_count(); ++j) {
    speed.clear();
    for (int i = 0; i < sample_count_; ++i) {
      const int k = ahead[static_cast<std::size_t>(i)];
      if (k < 0) continue;
      speed.push_back(math::geodesic_angle(sample_rotations(i)[j], sample_rotations(k)[j]) / span);
    }
    if (speed.empty()) continue;
    const auto at = static_cast<std::size_t>(std::min<double>(static_cast<double>(speed.size() - 1), std::floor(quantile * static_cast<double>(speed.size()))));
    std::nth_element(speed.begin(), speed.begin() + static_cast<std::ptrdiff_t>(at), speed.end());
    out[static_cast<std::size_t>(j)] = speed[at];
  }
  return out;
}

inline PoseDatabase PoseDatabase::from_samples(const Skeleton& skeleton, std::vector<glm::quat> rotations,
                                               std::vector<SampleSource> sources, std::vector<int> successors,
                                               std::vector<std::string> clip_names, const DatabaseOptions& options) {
  PoseDatabase db;
  db.skeleton_ = skeleton;
  db.options_ = options;
  const std::size_t n = static_cast<std::size_t>(skeleton.joint_count());
  if (n == 0) throw Error("", 0, "PoseDatabase: empty skeleton");
  if (sources.size() > static_cast<std::size_t>(std::numeric_limits<int>::max() - 1))
    throw Error("", 0, "PoseDatabase: more than 2^31 - 2 samples");
  if (rotations.size() != sources.size() * n || successors.size() != sources.size())
    throw Error("", 0, "PoseDatabase: rotations, sources and successors do not describe the same number of samples");
  db.sample_count_ = static_cast<int>(sources.size());
  for (glm::quat& q : rotations) {
    if (!math::is_unit(q, 1e-2f)) throw Error("", 0, "PoseDatabase: a sample rotation is not a finite unit quaternion");
    q = math::normalize_or_identity(q);
  }
  db.own_rotations_ = std::move(rotations);
  db.own_provenance_.resize(3 * sources.size());
  for (std::size_t s = 0; s < sources.size(); ++s) {
    db.own_provenance_[3 * s] = sources[s].clip;
    db.own_provenance_[3 * s + 1] = sources[s].frame;
    db.own_provenance_[3 * s + 2] = sources[s].mirrored ? 1 : 0;
  }
  db.own_successors_ = std::move(successors);
  db.clip_names_ = std::move(clip_names);
  db.bind_owned();
  db.finish("PoseDatabase");
  return db;
}

inline void PoseDatabase::bind_owned() noexcept {
  rot_ = own_rotations_.data();
  prov_ = own_provenance_.data();
  next_ = own_successors_.data();
  feat_ = own_features_.data();
}

inline PoseDatabase& PoseDatabase::operator=(const PoseDatabase& o) {
  if (this == &o) return *this;
  skeleton_ = o.skeleton_;
  options_ = o.options_;
  sample_count_ = o.sample_count_;
  stride_ = o.stride_;
  clip_names_ = o.clip_names_;
  feature_joints_ = o.feature_joints_;
  joint_block_ = o.joint_block_;
  constant_rotation_ = o.constant_rotation_;
  own_rotations_ = o.own_rotations_;
  own_provenance_ = o.own_provenance_;
  own_successors_ = o.own_successors_;
  own_features_ = o.own_features_;
  file_ = o.file_;
  if (file_) {  // views into the shared read-only copy of the file stay valid
    rot_ = o.rot_;
    prov_ = o.prov_;
    next_ = o.next_;
    feat_ = o.feat_;
  } else {
    bind_owned();
  }
  return *this;
}

inline PoseDatabase& PoseDatabase::operator=(PoseDatabase&& o) noexcept {
  if (this == &o) return *this;
  skeleton_ = std::move(o.skeleton_);
  options_ = o.options_;
  sample_count_ = o.sample_count_;
  stride_ = o.stride_;
  clip_names_ = std::move(o.clip_names_);
  feature_joints_ = std::move(o.feature_joints_);
  joint_block_ = std::move(o.joint_block_);
  constant_rotation_ = std::move(o.constant_rotation_);
  own_rotations_ = std::move(o.own_rotations_);  // buffers move: the views stay valid
  own_provenance_ = std::move(o.own_provenance_);
  own_successors_ = std::move(o.own_successors_);
  own_features_ = std::move(o.own_features_);
  file_ = std::move(o.file_);
  rot_ = o.rot_;
  prov_ = o.prov_;
  next_ = o.next_;
  feat_ = o.feat_;
  o.sample_count_ = 0;
  o.rot_ = nullptr;
  o.prov_ = nullptr;
  o.next_ = nullptr;
  o.feat_ = nullptr;
  return *this;
}

inline void PoseDatabase::validate_links(const std::string& where, bool check_rotations) const {
  for (int s = 0; s < sample_count_; ++s) {
    const int next = next_[static_cast<std::size_t>(s)];
    if (next < -1 || next >= sample_count_)
      throw Error(where, 0, "sample " + std::to_string(s) + " has successor " + std::to_string(next) + " outside the database");
    const int clip = prov_[3 * static_cast<std::size_t>(s)];
    if (clip < 0 || clip >= clip_count())
      throw Error(where, 0, "sample " + std::to_string(s) + " names clip " + std::to_string(clip) + " of " + std::to_string(clip_count()));
  }
  if (!check_rotations) return;
  // Unit norm within ~1e-3 (squared norm within 2e-3; NaN fails), in blocks without
  // a branch per rotation so that a 1M-sample cache is checked in ~0.1 s.
  const std::size_t total = static_cast<std::size_t>(sample_count_) * static_cast<std::size_t>(joint_count());
  constexpr std::size_t kBlock = 1024;
  for (std::size_t b = 0; b < total; b += kBlock) {
    const std::size_t e = std::min(total, b + kBlock);
    int bad = 0;
    for (std::size_t i = b; i < e; ++i) {
      const glm::quat& q = rot_[i];
      const float n2 = q.w * q.w + q.x * q.x + q.y * q.y + q.z * q.z;
      bad |= !(std::fabs(n2 - 1.f) <= 2e-3f);
    }
    if (!bad) continue;
    for (std::size_t i = b; i < e; ++i)
      if (!math::is_unit(rot_[i], 1e-3f))
        throw Error(where, 0, "sample " + std::to_string(i / static_cast<std::size_t>(joint_count())) + " joint " +
                                  std::to_string(i % static_cast<std::size_t>(joint_count())) + " has a non-unit rotation");
  }
}

inline void PoseDatabase::finish(const std::string& where) {
  validate_links(where);
  const int n = joint_count();
  const std::size_t nu = static_cast<std::size_t>(n);
  // Constant joints: every sample within the tolerance of sample 0; then snapped.
  feature_joints_.clear();
  joint_block_.assign(nu, -1);
  constant_rotation_.assign(nu, math::identity());
  for (int j = 0; j < n; ++j) {
    const auto ju = static_cast<std::size_t>(j);
    bool constant = sample_count_ > 0;
    const glm::quat ref = sample_count_ > 0 ? own_rotations_[ju] : math::identity();
    // geodesic angle <= tol  <=>  |dot| >= cos(tol / 2), in double for resolution.
    const double cos_half = std::cos(0.5 * static_cast<double>(options_.constant_joint_tolerance_rad));
    for (int s = 1; constant && s < sample_count_; ++s) {
      const glm::quat& q = own_rotations_[static_cast<std::size_t>(s) * nu + ju];
      const double d = static_cast<double>(ref.w) * q.w + static_cast<double>(ref.x) * q.x + static_cast<double>(ref.y) * q.y +
                       static_cast<double>(ref.z) * q.z;
      constant = std::fabs(d) >= cos_half;
    }
    if (constant) {
      constant_rotation_[ju] = ref;
      for (int s = 0; s < sample_count_; ++s) own_rotations_[static_cast<std::size_t>(s) * nu + ju] = ref;
    } else {
      feature_joints_.push_back(j);
    }
  }
  // Blocks in decreasing order of variance (mean squared feature distance to the
  // joint's mean, on at most ~65k samples): the search kernels check their early exit
  // every 48 floats, and the joints that differ most between samples reach the bound
  // first. Ties keep joint order.
  {
    const int step = std::max(1, sample_count_ / 65536);
    std::vector<double> variance(nu, 0.0);
    for (int j : feature_joints_) {
      double mean[9] = {0, 0, 0, 0, 0, 0, 0, 0, 0}, sq = 0.0;
      int used = 0;
      for (int s = 0; s < sample_count_; s += step, ++used) {
        float f[9];
        rotation_feature(own_rotations_[static_cast<std::size_t>(s) * nu + static_cast<std::size_t>(j)], f);
        for (int i = 0; i < 9; ++i) {
          mean[i] += f[i];
          sq += static_cast<double>(f[i]) * f[i];
        }
      }
      double m2 = 0.0;
      for (double m : mean) m2 += (m / used) * (m / used);
      variance[static_cast<std::size_t>(j)] = used > 0 ? sq / used - m2 : 0.0;
    }
    std::stable_sort(feature_joints_.begin(), feature_joints_.end(),
                     [&](int a, int b) { return variance[static_cast<std::size_t>(a)] > variance[static_cast<std::size_t>(b)]; });
    for (std::size_t b = 0; b < feature_joints_.size(); ++b) joint_block_[static_cast<std::size_t>(feature_joints_[b])] = static_cast<int>(b);
  }
  const int dim = feature_dimension();
  stride_ = std::max(8, (dim + 7) / 8 * 8);
  own_features_.assign(static_cast<std::size_t>(sample_count_) * static_cast<std::size_t>(stride_), 0.f);
  for (int s = 0; s < sample_count_; ++s) {
    float* row = own_features_.data() + static_cast<std::size_t>(s) * static_cast<std::size_t>(stride_);
    const glm::quat* q = own_rotations_.data() + static_cast<std::size_t>(s) * nu;
    for (std::size_t b = 0; b < feature_joints_.size(); ++b)
      rotation_feature(q[feature_joints_[b]], row + kFeatureFloatsPerJoint * b);
  }
  bind_owned();
}

inline std::size_t PoseDatabase::mapped_bytes() const noexcept { return file_ ? file_->size() : 0; }

inline std::size_t PoseDatabase::memory_bytes() const noexcept {
  std::size_t names = 0;
  for (const std::string& s : clip_names_) names += s.capacity();
  return own_rotations_.capacity() * sizeof(glm::quat) + own_features_.capacity() * sizeof(float) +
         own_provenance_.capacity() * sizeof(std::int32_t) + own_successors_.capacity() * sizeof(int) + names + mapped_bytes();
}

inline void PoseDatabase::save(const std::string& path) const {
  if (!detail::host_is_little_endian())
    throw Error(path, 0, "pose database cache: writing on a big-endian host is not supported (the format is little-endian)");
  detail::MetaWriter m;
  m.f64(options_.frame_rate_hz);
  m.u8(options_.mirror ? 1 : 0);
  m.u8(static_cast<std::uint8_t>(options_.root));
  m.i32(options_.skip_leading_frames);
  m.f32(options_.constant_joint_tolerance_rad);
  m.str(skeleton_.name());
  for (int j = 0; j < joint_count(); ++j) {
    const JointDesc& d = skeleton_.joint(j);
    m.str(d.name);
    m.i32(d.parent);
    m.raw(&d.offset_m, 12);
    m.str(d.mirror);
    m.u8(d.has_end_site ? 1 : 0);
    m.raw(&d.end_site_m, 12);
    m.i32(d.source_index);
  }
  for (const std::string& s : clip_names_) m.str(s);
  for (int j : feature_joints_) m.u8(static_cast<std::uint8_t>(j));  // block order

  detail::CacheHeader h{};
  std::memcpy(h.magic, detail::kCacheMagic, 8);
  h.version = detail::kCacheVersion;
  h.byte_order = detail::kByteOrderMark;
  h.joint_count = static_cast<std::uint32_t>(joint_count());
  h.clip_count = static_cast<std::uint32_t>(clip_names_.size());
  h.sample_count = static_cast<std::uint64_t>(sample_count_);
  h.feature_stride = static_cast<std::uint32_t>(stride_);
  h.feature_joint_count = static_cast<std::uint32_t>(feature_joints_.size());
  h.meta_bytes = m.b.size();
  const detail::CacheLayout layout = detail::CacheLayout::of(h);
  h.file_bytes = layout.end;

  // Sections in file order, with the zero padding that aligns each one.
  const std::size_t count = static_cast<std::size_t>(sample_count_);
  const std::size_t rot_floats = count * static_cast<std::size_t>(joint_count()) * 4;
  std::vector<float> rot_swizzled;  // only for GLM builds that store w first
  const void* rot = rot_;
  if (!detail::quat_memory_is_xyzw()) {
    rot_swizzled.resize(rot_floats);
    for (std::size_t i = 0; i < rot_floats / 4; ++i) {
      rot_swizzled[4 * i] = rot_[i].x;
      rot_swizzled[4 * i + 1] = rot_[i].y;
      rot_swizzled[4 * i + 2] = rot_[i].z;
      rot_swizzled[4 * i + 3] = rot_[i].w;
    }
    rot = rot_swizzled.data();
  }
  struct Piece {
    std::uint64_t offset;
    const void* data;
    std::size_t bytes;
  };
  const Piece pieces[] = {
      {layout.meta, m.b.data(), m.b.size()},
      {layout.rotations, rot, rot_floats * 4},
      {layout.features, feat_, count * static_cast<std::size_t>(stride_) * 4},
      {layout.provenance, prov_, count * 12},
      {layout.successors, next_, count * 4},
  };
  static const unsigned char zeros[64] = {};
  detail::Checksum64 sum(1);
  std::uint64_t at = detail::kCacheHeaderBytes;
  for (const Piece& p : pieces) {
    if (p.offset > at) sum.update(zeros, static_cast<std::size_t>(p.offset - at));
    if (p.bytes) sum.update(p.data, p.bytes);
    at = p.offset + p.bytes;
  }
  h.payload_checksum = sum.finish();
  at = detail::kCacheHeaderBytes;
  h.header_checksum = detail::checksum64(&h, 120, 0);

  // A temporary of its own beside the cache (O_EXCL, random name), renamed into place:
  // concurrent saves of one cache each rename a complete file, a concurrent load sees
  // the old or a new complete file, and a symlink planted at a predictable name is
  // never written through (detail/atomic_file.hpp).
  detail::AtomicFile out(path);
  out.write(&h, sizeof h);
  for (const Piece& p : pieces) {
    if (p.offset > at) out.write(zeros, static_cast<std::size_t>(p.offset - at));
    if (p.bytes) out.write(p.data, p.bytes);
    at = p.offset + p.bytes;
  }
  out.commit();
}

inline PoseDatabase PoseDatabase::load(const std::string& path) {
  static_assert(std::numeric_limits<float>::is_iec559 && sizeof(float) == 4, "the cache format needs IEEE-754 binary32 floats");
  static_assert(sizeof(glm::quat) == 16 && alignof(glm::quat) <= 64, "unexpected glm::quat layout");
  if (!detail::host_is_little_endian())
    throw Error(path, 0, "pose database cache: reading on a big-endian host is not supported (the format is little-endian)");
  auto file = std::make_shared<const detail::FileCopy>(path);
  const std::size_t size = file->size();
  if (size < detail::kCacheHeaderBytes)
    throw Error(path, 0, "pose database cache: file is " + std::to_string(size) +
                             " bytes, shorter than the 128-byte header (truncated or not a cache)");
  detail::CacheHeader h;
  std::memcpy(&h, file->data(), sizeof h);
  if (std::memcmp(h.magic, detail::kCacheMagic, 8) != 0)
    throw Error(path, 0, "pose database cache: wrong magic (not a posegraft pose database cache)");
  if (h.byte_order != detail::kByteOrderMark)
    throw Error(path, 0, "pose database cache: byte-order mark mismatch (file written with another byte order, or damaged)");
  if (h.version != detail::kCacheVersion)
    throw Error(path, 0, "pose database cache: format version " + std::to_string(h.version) + ", this build reads version " +
                             std::to_string(detail::kCacheVersion));
  if (detail::checksum64(&h, 120, 0) != h.header_checksum)
    throw Error(path, 0, "pose database cache: header checksum mismatch (damaged header)");
  // Limits first (so that the layout arithmetic cannot overflow), then the layout.
  if (h.joint_count == 0 || h.joint_count > static_cast<std::uint32_t>(kMaxJoints))
    throw Error(path, 0, "pose database cache: joint count " + std::to_string(h.joint_count) + " outside 1.." + std::to_string(kMaxJoints));
  if (h.sample_count >= static_cast<std::uint64_t>(std::numeric_limits<int>::max()))
    throw Error(path, 0, "pose database cache: absurd sample count " + std::to_string(h.sample_count));
  if (h.meta_bytes > detail::kMaxMetaBytes) throw Error(path, 0, "pose database cache: absurd metadata size " + std::to_string(h.meta_bytes));
  if (h.feature_joint_count > h.joint_count || h.feature_stride % 8 != 0 ||
      h.feature_stride != std::max<std::uint32_t>(8, (9 * h.feature_joint_count + 7) / 8 * 8))
    throw Error(path, 0, "pose database cache: inconsistent feature layout (" + std::to_string(h.feature_joint_count) + " joints, stride " +
                             std::to_string(h.feature_stride) + ")");
  if (h.clip_count > h.meta_bytes / 4) throw Error(path, 0, "pose database cache: absurd clip count " + std::to_string(h.clip_count));
  const detail::CacheLayout layout = detail::CacheLayout::of(h);
  if (h.file_bytes != layout.end)
    throw Error(path, 0, "pose database cache: announced file size " + std::to_string(h.file_bytes) + " does not match its sections (" +
                             std::to_string(layout.end) + ")");
  if (size < layout.end)
    throw Error(path, 0, "pose database cache: truncated: " + std::to_string(size) + " bytes, the header announces " + std::to_string(layout.end));
  if (size > layout.end)
    throw Error(path, 0, "pose database cache: " + std::to_string(size - layout.end) + " bytes of trailing data after the announced content (damaged)");
  // Padding between sections must be zero (then every byte of the file is checked).
  {
    const std::uint64_t ends[] = {layout.meta + h.meta_bytes, layout.rotations + h.sample_count * h.joint_count * 16,
                                  layout.features + h.sample_count * h.feature_stride * 4, layout.provenance + h.sample_count * 12};
    const std::uint64_t next[] = {layout.rotations, layout.features, layout.provenance, layout.successors};
    for (int i = 0; i < 4; ++i)
      for (std::uint64_t b = ends[i]; b < next[i]; ++b)
        if (file->data()[b] != 0) throw Error(path, 0, "pose database cache: non-zero padding between sections (damaged file)");
  }
  // The payload checksum (bytes 128 .. end) is accumulated in file order by the
  // passes below that also check the content, so each section is read once.
  detail::Checksum64 sum(1);
  sum.update(file->data() + layout.meta, static_cast<std::size_t>(layout.rotations - layout.meta));

  detail::MetaReader m(file->data() + layout.meta, static_cast<std::size_t>(h.meta_bytes), path);
  PoseDatabase db;
  DatabaseOptions& o = db.options_;
  o.frame_rate_hz = m.f64();
  o.mirror = m.u8() != 0;
  const std::uint8_t root = m.u8();
  if (root > 1) throw Error(path, 0, "pose database cache: unknown root handling " + std::to_string(root));
  o.root = static_cast<RootHandling>(root);
  o.skip_leading_frames = m.i32();
  o.constant_joint_tolerance_rad = m.f32();
  const std::string skeleton_name = m.str();
  const std::size_t joints = h.joint_count;
  std::vector<JointDesc> descs(joints);
  for (JointDesc& d : descs) {
    d.name = m.str();
    d.parent = m.i32();
    m.raw(&d.offset_m, 12);
    d.mirror = m.str();
    d.has_end_site = m.u8() != 0;
    m.raw(&d.end_site_m, 12);
    d.source_index = m.i32();
  }
  db.clip_names_.resize(h.clip_count);
  for (std::string& s : db.clip_names_) s = m.str();
  db.joint_block_.assign(joints, -1);
  for (std::uint32_t b = 0; b < h.feature_joint_count; ++b) {
    const std::uint8_t j = m.u8();
    if (j >= joints || db.joint_block_[j] >= 0) throw Error(path, 0, "pose database cache: invalid feature-joint list (damaged file)");
    db.joint_block_[j] = static_cast<int>(b);
    db.feature_joints_.push_back(j);
  }
  if (!m.at_end()) throw Error(path, 0, "pose database cache: unexpected bytes at the end of the metadata section");
  try {
    db.skeleton_ = Skeleton(std::move(descs), skeleton_name, path);
  } catch (const Error& e) {
    throw Error(path, 0, std::string("pose database cache: invalid skeleton: ") + e.what());
  }
  // The views point into the file's copy (64-byte aligned sections).
  db.file_ = file;
  db.sample_count_ = static_cast<int>(h.sample_count);
  db.stride_ = static_cast<int>(h.feature_stride);
  const unsigned char* base = file->data();
  db.feat_ = reinterpret_cast<const float*>(base + layout.features);
  db.prov_ = reinterpret_cast<const std::int32_t*>(base + layout.provenance);
  db.next_ = reinterpret_cast<const int*>(base + layout.successors);
  const float* file_rot = reinterpret_cast<const float*>(base + layout.rotations);
  if (detail::quat_memory_is_xyzw()) {
    db.rot_ = reinterpret_cast<const glm::quat*>(file_rot);
  } else {  // GLM_FORCE_QUAT_DATA_WXYZ builds: an owned, reordered copy
    db.own_rotations_.resize(static_cast<std::size_t>(h.sample_count) * joints);
    for (std::size_t i = 0; i < db.own_rotations_.size(); ++i)
      db.own_rotations_[i] = math::quat_wxyz(file_rot[4 * i + 3], file_rot[4 * i], file_rot[4 * i + 1], file_rot[4 * i + 2]);
    db.rot_ = db.own_rotations_.data();
  }
  db.constant_rotation_.assign(joints, math::identity());
  if (db.sample_count_ > 0)
    for (std::size_t j = 0; j < joints; ++j)
      if (db.joint_block_[j] < 0) db.constant_rotation_[j] = db.rot_[j];
  // Rotations: checksum and unit norms, one pass. Rows: checksum and verification in
  // one pass. The rows drive the search (box bounds, distances, tree splits) and must be
  // exactly the features of their rotations, with zero padding, constant joints
  // constant: so a file with valid checksums cannot feed the search a NaN (fuzzing
  // finding tests/fuzz/corpus/pose_database/finding-nan_feature_row.pgdb) or rows that
  // disagree with the rotations. Content errors are reported after the checksum
  // comparison, so that random damage is reported as damage.
  long long first_bad_row = -1, first_bad_rotation = -1;
  const std::size_t rot_bytes = joints * 16;
  for (int s = 0; s < db.sample_count_; ++s) {
    sum.update(file_rot + static_cast<std::size_t>(s) * joints * 4, rot_bytes);
    const glm::quat* q = db.rot_ + static_cast<std::size_t>(s) * joints;
    bool unit = true;
    for (std::size_t j = 0; j < joints; ++j) {
      const float n2 = q[j].w * q[j].w + q[j].x * q[j].x + q[j].y * q[j].y + q[j].z * q[j].z;
      unit = unit && std::fabs(n2 - 1.f) <= 2e-3f;  // NaN fails
    }
    if (!unit && first_bad_rotation < 0) first_bad_rotation = s;
  }
  const std::uint64_t rot_end = layout.rotations + h.sample_count * rot_bytes;
  sum.update(base + rot_end, static_cast<std::size_t>(layout.features - rot_end));
  const std::size_t row_bytes = static_cast<std::size_t>(db.stride_) * 4;
  for (int s = 0; s < db.sample_count_; ++s) {
    const glm::quat* q = db.rot_ + static_cast<std::size_t>(s) * joints;
    const float* row = db.feat_ + static_cast<std::size_t>(s) * static_cast<std::size_t>(db.stride_);
    sum.update(row, row_bytes);
    bool ok = true;
    for (std::size_t b = 0; b < db.feature_joints_.size(); ++b) {
      float f[9];
      rotation_feature(q[db.feature_joints_[b]], f);
      ok = ok && std::memcmp(f, row + kFeatureFloatsPerJoint * b, sizeof f) == 0;
    }
    for (int d = db.feature_dimension(); d < db.stride_; ++d) ok = ok && row[d] == 0.f;
    for (std::size_t j = 0; j < joints; ++j)
      ok = ok && (db.joint_block_[j] >= 0 || std::memcmp(&q[j], &db.constant_rotation_[j], sizeof(glm::quat)) == 0);
    if (!ok && first_bad_row < 0) first_bad_row = s;
  }
  const std::uint64_t feat_end = layout.features + h.sample_count * row_bytes;
  sum.update(base + feat_end, static_cast<std::size_t>(size - feat_end));  // provenance, successors, padding
  if (sum.finish() != h.payload_checksum) throw Error(path, 0, "pose database cache: checksum mismatch (damaged file)");
  if (first_bad_rotation >= 0)
    throw Error(path, 0, "pose database cache: sample " + std::to_string(first_bad_rotation) + " has a non-unit rotation");
  if (first_bad_row >= 0)
    throw Error(path, 0, "pose database cache: sample " + std::to_string(first_bad_row) +
                             ": feature row or constant joint does not match the rotations (damaged or forged file)");
  db.validate_links(path, /*check_rotations=*/false);
  return db;
}

namespace detail {

inline FileCopy::FileCopy(const std::string& path) {
#if defined(__unix__) || defined(__APPLE__)
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) throw Error(path, 0, std::string("pose database cache: cannot open file: ") + std::strerror(errno));
  struct stat st;
  if (::fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) {
    ::close(fd);
    throw Error(path, 0, "pose database cache: not a regular file");
  }
  size_ = static_cast<std::size_t>(st.st_size);
  if (size_ > 0) {
    // A private copy in anonymous memory, so that nothing on the per-frame path reads
    // the file: a mapping of the file died of SIGBUS in the search when the file was
    // truncated while a stream ran. MAP_POPULATE (Linux) faults the pages in with one
    // call, faster than one fault per page during the read (docs/benchmarks.md#loading:
    // 1 GB copied in ~0.3 s; huge pages were slower on the machine measured).
#ifdef MAP_POPULATE
    const int flags = MAP_PRIVATE | MAP_ANONYMOUS | MAP_POPULATE;
#else
    const int flags = MAP_PRIVATE | MAP_ANONYMOUS;
#endif
    void* p = ::mmap(nullptr, size_, PROT_READ | PROT_WRITE, flags, -1, 0);
    if (p == MAP_FAILED) {
      ::close(fd);
      throw Error(path, 0, "pose database cache: cannot allocate " + std::to_string(size_) + " bytes for the file");
    }
    auto* out = static_cast<unsigned char*>(p);
    std::size_t got = 0;
    int error_number = 0;
    while (got < size_) {
      const ssize_t n = ::read(fd, out + got, size_ - got);
      if (n < 0 && errno == EINTR) continue;
      if (n <= 0) {
        error_number = n < 0 ? errno : 0;
        break;
      }
      got += static_cast<std::size_t>(n);
    }
    if (got < size_) {
      ::munmap(p, size_);
      ::close(fd);
      throw Error(path, 0, error_number ? std::string("pose database cache: read error: ") + std::strerror(error_number)
                                        : std::string("pose database cache: the file shrank while it was read"));
    }
    ::mprotect(p, size_, PROT_READ);  // read-only from here on, as the file was
    data_ = out;
    anonymous_pages_ = true;
  }
  ::close(fd);
#else
  std::FILE* f = std::fopen(path.c_str(), "rb");
  if (!f) throw Error(path, 0, "pose database cache: cannot open file");
  std::fseek(f, 0, SEEK_END);
  const long long n = std::ftell(f);
  std::rewind(f);
  if (n < 0) {
    std::fclose(f);
    throw Error(path, 0, "pose database cache: cannot determine the file size");
  }
  size_ = static_cast<std::size_t>(n);
  auto* buf = static_cast<unsigned char*>(::operator new(size_ ? size_ : 1, std::align_val_t(64)));
  const bool ok = size_ == 0 || std::fread(buf, 1, size_, f) == size_;
  std::fclose(f);
  if (!ok) {
    ::operator delete(buf, std::align_val_t(64));
    throw Error(path, 0, "pose database cache: read error");
  }
  data_ = buf;
#endif
}

inline FileCopy::~FileCopy() {
#if defined(__unix__) || defined(__APPLE__)
  if (anonymous_pages_) ::munmap(const_cast<unsigned char*>(data_), size_);
#else
  ::operator delete(const_cast<unsigned char*>(data_), std::align_val_t(64));
#endif
}

}  // namespace detail

}  // namespace posegraft
