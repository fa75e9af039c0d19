// posegraft/detail/atomic_file.hpp -- the temporary-file-and-rename machinery behind
// io::write_text_file_atomic, io::AtomicOutputs and PoseDatabase::save (setup time).
//
// What a write to `path` does (docs/reliability.md, "Outputs"):
//   * The destination is `path`, or, when `path` is a symbolic link, the file the
//     link chain ends at (the link itself stays a link). Anything else that is not a
//     regular file (a directory, a device node, a FIFO, a socket) is refused before a
//     byte is written.
//   * The content goes to a new temporary file in the destination's folder, created
//     with O_EXCL (never an existing file, never through a planted symlink) under a
//     short name, ".posegraft-" + 8 random characters, so that a long destination
//     name cannot push it past NAME_MAX. A file being replaced keeps its mode (and,
//     where the process may set them, owner and group); a new file gets 0666 minus the
//     umask, as any created file.
//   * Only when everything is written is the temporary renamed over the destination:
//     a reader of the destination sees the old file or the complete new one. On any
//     failure the temporary is removed and the destination is untouched.
//   * Hard links: rename gives the destination a new inode, so other names of a
//     hard-linked file keep the old content (the price of atomicity).
//   * Temporaries being written are listed in a fixed, allocation-free table that
//     remove_registered_temp_files() (async-signal-safe) deletes; a tool calls
//     io::clean_up_temp_files_on_signals() once so that SIGINT, SIGTERM and SIGHUP
//     remove them before the process dies.
//
// Not part of the public API: include posegraft/setup/io/text_file.hpp.
// Thread safety: distinct AtomicFile objects may be used concurrently.
#pragma once

#include "posegraft/error.hpp"

#include <atomic>
#include <cerrno>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <string>

#if defined(__unix__) || defined(__APPLE__)
#define POSEGRAFT_POSIX_FILES 1
#include <fcntl.h>
#include <signal.h>
#include <sys/stat.h>
#include <unistd.h>
#else
#include <filesystem>
#endif

namespace posegraft::detail {

// --- the table of temporaries in progress (for signal handlers) ---------------------

inline constexpr int kTempFileSlots = 16;
inline constexpr std::size_t kTempFilePathMax = 4096;

struct TempFileSlot {
  std::atomic<int> state{0};  // 0 free, 1 being filled, 2 holds a temporary's path
  char path[kTempFilePathMax] = {};
};
inline TempFileSlot temp_file_slots[kTempFileSlots];

/// Lists `path` for remove_registered_temp_files(); returns the slot, or -1 when the
/// table is full or the path too long (the file is then only removed on ordinary failure).
inline int register_temp_file(const std::string& path) noexcept {
  if (path.size() >= kTempFilePathMax) return -1;
  for (int i = 0; i < kTempFileSlots; ++i) {
    int expected = 0;
    if (temp_file_slots[i].state.compare_exchange_strong(expected, 1)) {
      std::memcpy(temp_file_slots[i].path, path.c_str(), path.size() + 1);
      temp_file_slots[i].state.store(2);
      return i;
    }
  }
  return -1;
}

inline void unregister_temp_file(int slot) noexcept {
  if (slot >= 0) temp_file_slots[slot].state.store(0);
}

/// Removes every listed temporary. Async-signal-safe (atomics and unlink only).
inline void remove_registered_temp_files() noexcept {
#if defined(POSEGRAFT_POSIX_FILES)
  for (TempFileSlot& s : temp_file_slots)
    if (s.state.load() == 2) ::unlink(s.path);
#else
  for (TempFileSlot& s : temp_file_slots)
    if (s.state.load() == 2) std::remove(s.path);
#endif
}

// --- the destination of a write -------------------------------------------------------

/// Everything up to and including the last '/' of `path` ("" for a bare name).
inline std::string folder_of(const std::string& path) {
  const std::size_t slash = path.rfind('/');
  return slash == std::string::npos ? std::string() : path.substr(0, slash + 1);
}

struct WriteTarget {
  std::string path;  ///< where the content goes: the path given, or its symlink chain's end
  bool exists = false;
  unsigned mode = 0;  ///< permission bits of the existing file
  long long uid = -1, gid = -1;
  unsigned long long device = 0, inode = 0;  ///< identity of the existing file
};

/// The destination of a write to `path` (see the header comment). Throws
/// posegraft::Error naming `path` when it exists and is not a regular file.
inline WriteTarget resolve_write_target(const std::string& path) {
  WriteTarget t;
  t.path = path;
  if (path.empty()) throw Error(path, 0, "empty output path");
#if defined(POSEGRAFT_POSIX_FILES)
  for (int hops = 0;; ++hops) {
    struct stat st;
    if (::lstat(t.path.c_str(), &st) != 0) {
      if (errno == ENOENT) return t;  // a new file; its folder is checked when the temporary is created
      throw Error(path, 0, "cannot inspect '" + t.path + "': " + std::strerror(errno));
    }
    if (S_ISLNK(st.st_mode)) {
      if (hops >= 40) throw Error(path, 0, "too many levels of symbolic links");
      std::string link(static_cast<std::size_t>(st.st_size > 0 ? st.st_size : 255) + 1, '\0');
      const ssize_t n = ::readlink(t.path.c_str(), &link[0], link.size());
      if (n <= 0 || static_cast<std::size_t>(n) >= link.size())
        throw Error(path, 0, "cannot read the symbolic link '" + t.path + "'");
      link.resize(static_cast<std::size_t>(n));
      t.path = link[0] == '/' ? link : folder_of(t.path) + link;
      continue;
    }
    if (!S_ISREG(st.st_mode)) {
      const char* kind = S_ISDIR(st.st_mode)   ? "a directory"
                         : S_ISCHR(st.st_mode) ? "a character device"
                         : S_ISBLK(st.st_mode) ? "a block device"
                         : S_ISFIFO(st.st_mode) ? "a FIFO"
                         : S_ISSOCK(st.st_mode) ? "a socket"
                                                : "not a regular file";
      throw Error(path, 0, std::string("refusing to replace ") + kind + (t.path != path ? " ('" + t.path + "')" : "") +
                               ": only a regular file is replaced by an output");
    }
    t.exists = true;
    t.mode = static_cast<unsigned>(st.st_mode & 07777);
    t.uid = static_cast<long long>(st.st_uid);
    t.gid = static_cast<long long>(st.st_gid);
    t.device = static_cast<unsigned long long>(st.st_dev);
    t.inode = static_cast<unsigned long long>(st.st_ino);
    return t;
  }
#else
  std::error_code ec;
  const std::filesystem::file_status s = std::filesystem::status(path, ec);
  if (std::filesystem::exists(s)) {
    if (!std::filesystem::is_regular_file(s))
      throw Error(path, 0, "refusing to replace something that is not a regular file");
    t.exists = true;
  }
  return t;
#endif
}

// --- a temporary file renamed into place -----------------------------------------------

inline std::atomic<unsigned long long>& temp_name_counter() noexcept {
  static std::atomic<unsigned long long> counter{0};
  return counter;
}

/// 8 characters of [0-9a-v] mixing the clock, a counter, the process and `salt`.
inline std::string random_temp_suffix(const void* salt) {
  std::uint64_t x = static_cast<std::uint64_t>(std::chrono::steady_clock::now().time_since_epoch().count());
  x ^= (temp_name_counter()++ + 1) * 0x9E3779B97F4A7C15ULL;
  x ^= static_cast<std::uint64_t>(reinterpret_cast<std::uintptr_t>(salt)) << 17;
#if defined(POSEGRAFT_POSIX_FILES)
  x ^= static_cast<std::uint64_t>(::getpid()) << 40;
#endif
  x ^= x >> 33;  // splitmix64's finaliser
  x *= 0xFF51AFD7ED558CCDULL;
  x ^= x >> 33;
  x *= 0xC4CEB9FE1A85EC53ULL;
  x ^= x >> 33;
  std::string s(8, '0');
  for (char& c : s) {
    c = "0123456789abcdefghijklmnopqrstuv"[x & 31];
    x >>= 5;
  }
  return s;
}

/// One output written to a temporary beside its destination, then renamed into place
/// by commit(). The destructor removes the temporary when commit() did not happen.
/// Every failure throws posegraft::Error naming the destination path given.
class AtomicFile {
 public:
  explicit AtomicFile(const std::string& path) : path_(path), target_(resolve_write_target(path)) { create_temp(); }
  AtomicFile(const AtomicFile&) = delete;
  AtomicFile& operator=(const AtomicFile&) = delete;
  ~AtomicFile() { discard(); }

  /// Appends `bytes` bytes to the temporary.
  void write(const void* data, std::size_t bytes);
  /// Closes the temporary (all content written); commit() calls it when needed.
  void close();
  /// Renames the temporary over the destination.
  void commit();
  /// Removes the temporary (nothing happens to the destination). No-op after commit().
  void discard() noexcept;

  const std::string& path() const noexcept { return path_; }
  const WriteTarget& target() const noexcept { return target_; }
  const std::string& temp_path() const noexcept { return temp_; }

 private:
  void create_temp();
  [[noreturn]] void fail(const std::string& what, int error_number);

  std::string path_;
  WriteTarget target_;
  std::string temp_;
  int slot_ = -1;
  bool open_ = false, finished_ = false;
#if defined(POSEGRAFT_POSIX_FILES)
  int fd_ = -1;
#else
  std::FILE* file_ = nullptr;
#endif
};

inline void AtomicFile::fail(const std::string& what, int error_number) {
  discard();
  throw Error(path_, 0, what + ": " + std::strerror(error_number));
}

inline void AtomicFile::create_temp() {
  const std::string folder = folder_of(target_.path);
  for (int attempt = 0; attempt < 100; ++attempt) {
    temp_ = folder + ".posegraft-" + random_temp_suffix(this);
    slot_ = register_temp_file(temp_);  // listed before it exists: a signal in between removes nothing of ours
#if defined(POSEGRAFT_POSIX_FILES)
    // O_EXCL: never an existing file, never through a symlink planted at the name.
    fd_ = ::open(temp_.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, target_.exists ? 0600 : 0666);
    if (fd_ >= 0) {
      open_ = true;
      if (target_.exists) {  // keep the replaced file's owner and mode (owner first: chown may clear set-id bits)
        if (::fchown(fd_, static_cast<uid_t>(target_.uid), static_cast<gid_t>(target_.gid)) != 0) {
          // only a privileged process may give a file away; the mode is still kept
        }
        if (::fchmod(fd_, static_cast<mode_t>(target_.mode)) != 0) fail("cannot set the mode of the temporary file '" + temp_ + "'", errno);
      }
      return;
    }
#else
    file_ = std::fopen(temp_.c_str(), "wbx");
    if (file_) {
      open_ = true;
      return;
    }
#endif
    const int e = errno;
    unregister_temp_file(slot_);
    slot_ = -1;
    if (e != EEXIST) {
      temp_.clear();
      throw Error(path_, 0, "cannot create a temporary file in '" + (folder.empty() ? std::string(".") : folder) +
                                "': " + std::strerror(e));
    }
  }
  temp_.clear();
  throw Error(path_, 0, "cannot create a temporary file: 100 names taken");
}

inline void AtomicFile::write(const void* data, std::size_t bytes) {
  const char* p = static_cast<const char*>(data);
#if defined(POSEGRAFT_POSIX_FILES)
  while (bytes > 0) {
    const ssize_t n = ::write(fd_, p, bytes);
    if (n < 0) {
      if (errno == EINTR) continue;
      fail("cannot write file", errno);
    }
    p += n;
    bytes -= static_cast<std::size_t>(n);
  }
#else
  if (bytes > 0 && std::fwrite(p, 1, bytes, file_) != bytes) fail("cannot write file", errno);
#endif
}

inline void AtomicFile::close() {
  if (!open_) return;
  open_ = false;
#if defined(POSEGRAFT_POSIX_FILES)
  const int r = ::close(fd_);
  fd_ = -1;
#else
  const int r = std::fclose(file_);
  file_ = nullptr;
#endif
  if (r != 0) fail("cannot write file", errno);
}

inline void AtomicFile::commit() {
  close();
#if defined(POSEGRAFT_POSIX_FILES)
  if (::rename(temp_.c_str(), target_.path.c_str()) != 0) fail("cannot move the written file into place", errno);
#else
  std::error_code ec;
  std::filesystem::rename(temp_, target_.path, ec);
  if (ec) fail("cannot move the written file into place", ec.value());
#endif
  unregister_temp_file(slot_);
  slot_ = -1;
  finished_ = true;
}

inline void AtomicFile::discard() noexcept {
  if (finished_) return;
  finished_ = true;
#if defined(POSEGRAFT_POSIX_FILES)
  if (open_) ::close(fd_);
  if (!temp_.empty()) ::unlink(temp_.c_str());
#else
  if (open_) std::fclose(file_);
  if (!temp_.empty()) std::remove(temp_.c_str());
#endif
  open_ = false;
  unregister_temp_file(slot_);
  slot_ = -1;
}

// --- signals ---------------------------------------------------------------------------

#if defined(POSEGRAFT_POSIX_FILES)
inline void temp_file_signal_handler(int signal_number) {
  remove_registered_temp_files();
  // SA_RESETHAND restored the default action; the signal is delivered again on return.
  ::raise(signal_number);
}
#endif

}  // namespace posegraft::detail
