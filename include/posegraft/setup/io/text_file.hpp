// posegraft/setup/io/text_file.hpp -- whole-file reads, atomic writes and the number
// scanning shared by posegraft's text readers (BVH, stream CSV, Kinect v2 CSV).
//
// Setup time only: these functions allocate and throw posegraft::Error.
//
// Atomic write (detail/atomic_file.hpp has the details): the content goes to a new
// temporary file in the destination's folder, which is then renamed over the
// destination. A reader of `path` sees either the old file or the complete new one,
// never a partial file, even when the writing process dies half way. Only a regular
// file is replaced (a directory, device node or FIFO at the path is refused); a
// symbolic link is followed and its target replaced; a replaced file keeps its mode.
// No fsync is done: this protects against a crashed process, not a power cut.
// AtomicOutputs does the same for several files at once: every one is written
// before any is renamed. Tools call clean_up_temp_files_on_signals() so that an
// interrupted run leaves no temporary behind.
//
// Thread safety: all functions are safe to call concurrently (on distinct paths).
#pragma once

#include "posegraft/detail/atomic_file.hpp"
#include "posegraft/error.hpp"

#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <memory>
#include <string>
#include <string_view>
#include <system_error>
#include <vector>

namespace posegraft::io {

/// The bytes of the file at `path`. Throws posegraft::Error(path, 0, ...) when it
/// cannot be opened or read.
std::string read_text_file(const std::string& path);

/// Writes `content` to `path` atomically (temporary file + rename). Throws
/// posegraft::Error(path, 0, ...) on failure -- among them `path` being a directory,
/// a device node or a FIFO; the temporary file is removed then and `path` is left
/// untouched.
void write_text_file_atomic(const std::string& path, std::string_view content);

/// The outputs of one run, all or nothing: add() writes each to its temporary file
/// at once (so a full disk shows there), commit() renames them all into place only
/// after every one is complete. Destroyed without commit(), or when add() or commit()
/// throws, it removes every temporary and leaves all destinations untouched. SIGINT,
/// SIGTERM and SIGHUP are held back during the renames (POSIX), so a signal leaves the
/// old set or the new one. (The renames are still not one atomic step: if one of them
/// fails, which needs the destination folder to change under the run, the earlier ones
/// stay done; a crash between two renames leaves a mix.) Two outputs that name one file
/// (the same path, or links to one file) are refused.
class AtomicOutputs {
 public:
  void add(const std::string& path, std::string_view content);
  void commit();

 private:
  std::vector<std::unique_ptr<posegraft::detail::AtomicFile>> files_;
};

/// For command-line tools: on SIGINT, SIGTERM or SIGHUP, first remove the temporary
/// files of writes in progress, then die of the signal as before. Also ignores SIGXFSZ,
/// so that exceeding a file-size limit is a write error (cleaned up, reported) instead
/// of a kill. Signals the program already handles or ignores are left alone. Call
/// once, at start-up. POSIX only (elsewhere it does nothing).
void clean_up_temp_files_on_signals();

namespace detail {

/// ASCII case-insensitive equality (keywords, column names, state words).
inline bool iequals(std::string_view a, std::string_view b) noexcept {
  if (a.size() != b.size()) return false;
  for (std::size_t i = 0; i < a.size(); ++i) {
    const char x = (a[i] >= 'A' && a[i] <= 'Z') ? static_cast<char>(a[i] - 'A' + 'a') : a[i];
    const char y = (b[i] >= 'A' && b[i] <= 'Z') ? static_cast<char>(b[i] - 'A' + 'a') : b[i];
    if (x != y) return false;
  }
  return true;
}

/// Space, tab, carriage return, vertical tab, form feed: everything that separates
/// fields inside one line. '\r' is here so that CRLF and LF files read alike.
inline bool is_blank(char c) noexcept { return c == ' ' || c == '\t' || c == '\r' || c == '\v' || c == '\f'; }

/// Parses a floating-point number occupying exactly [first, last). Accepts an
/// optional leading '+', plain and scientific notation; also "nan"/"inf", which the
/// caller rejects with is_finite so that the message can say "not finite" instead
/// of "not a number". Returns false when the text is not exactly one number.
inline bool parse_double(const char* first, const char* last, double& out) noexcept {
  if (first < last && *first == '+') ++first;
  if (first == last) return false;
  const std::from_chars_result r = std::from_chars(first, last, out, std::chars_format::general);
  if (r.ec == std::errc::result_out_of_range) {
    out = (*first == '-') ? -HUGE_VAL : HUGE_VAL;  // reported as "not finite" by the caller
    return r.ptr == last;
  }
  return r.ec == std::errc() && r.ptr == last;
}

/// Parses a non-negative decimal integer occupying exactly [first, last).
/// `overflow` is set when the digits are valid but do not fit.
inline bool parse_uint(const char* first, const char* last, unsigned long long& out, bool& overflow) noexcept {
  overflow = false;
  if (first < last && *first == '+') ++first;
  if (first == last) return false;
  const std::from_chars_result r = std::from_chars(first, last, out, 10);
  if (r.ec == std::errc::result_out_of_range && r.ptr == last) {
    overflow = true;
    return false;
  }
  return r.ec == std::errc() && r.ptr == last;
}

/// Quotes a field for an error message, shortened so that a binary file cannot
/// flood the message.
inline std::string quote(std::string_view text) {
  std::string out = "'";
  const std::size_t n = text.size() < 40 ? text.size() : 40;
  for (std::size_t i = 0; i < n; ++i) {
    const unsigned char c = static_cast<unsigned char>(text[i]);
    out += (c >= 32 && c < 127) ? static_cast<char>(c) : '?';
  }
  if (text.size() > n) out += "...";
  out += "'";
  return out;
}

/// Appends `value` to `out` with `digits` significant digits (printf's %.*g), using
/// to_chars (locale-independent, no iostreams).
inline void append_number(std::string& out, double value, int digits = 9) {
  char buffer[64];
  const std::to_chars_result r = std::to_chars(buffer, buffer + sizeof buffer, value, std::chars_format::general, digits);
  out.append(buffer, r.ptr);
}

/// Iterates over the lines of a text (LF or CRLF; a UTF-8 byte order mark at the
/// start is skipped), numbering them from 1. The line returned excludes "\n" and
/// a trailing "\r".
class LineReader {
 public:
  explicit LineReader(std::string_view text) noexcept : p_(text.data()), end_(text.data() + text.size()) {
    if (end_ - p_ >= 3 && static_cast<unsigned char>(p_[0]) == 0xEF && static_cast<unsigned char>(p_[1]) == 0xBB &&
        static_cast<unsigned char>(p_[2]) == 0xBF)
      p_ += 3;
  }
  bool next(std::string_view& line) noexcept {
    if (p_ == end_) return false;
    const char* nl = static_cast<const char*>(std::memchr(p_, '\n', static_cast<std::size_t>(end_ - p_)));
    const char* e = nl ? nl : end_;
    const char* start = p_;
    p_ = nl ? nl + 1 : end_;
    if (e > start && e[-1] == '\r') --e;
    line = std::string_view(start, static_cast<std::size_t>(e - start));
    ++number_;
    return true;
  }
  /// Number of the line last returned by next().
  long long number() const noexcept { return number_; }

 private:
  const char* p_;
  const char* end_;
  long long number_ = 0;
};

/// `text` without leading and trailing blanks.
inline std::string_view trim(std::string_view text) noexcept {
  std::size_t a = 0, b = text.size();
  while (a < b && is_blank(text[a])) ++a;
  while (b > a && is_blank(text[b - 1])) --b;
  return text.substr(a, b - a);
}

/// Splits `line` at every `separator` into trimmed fields (no quoting). Reuses
/// `fields`' storage.
inline void split_fields(std::string_view line, char separator, std::vector<std::string_view>& fields) {
  fields.clear();
  std::size_t start = 0;
  for (;;) {
    const std::size_t at = line.find(separator, start);
    if (at == std::string_view::npos) {
      fields.push_back(trim(line.substr(start)));
      return;
    }
    fields.push_back(trim(line.substr(start, at - start)));
    start = at + 1;
  }
}

}  // namespace detail

// ---------------------------------------------------------------------------
// Implementation
// ---------------------------------------------------------------------------

inline std::string read_text_file(const std::string& path) {
  std::FILE* f = std::fopen(path.c_str(), "rb");
  if (!f) throw Error(path, 0, std::string("cannot open file for reading: ") + std::strerror(errno));
  std::string content;
  char chunk[1 << 16];
  for (;;) {
    const std::size_t got = std::fread(chunk, 1, sizeof chunk, f);
    content.append(chunk, got);
    if (got < sizeof chunk) break;
  }
  const bool failed = std::ferror(f) != 0;
  const int e = errno;
  std::fclose(f);
  if (failed) throw Error(path, 0, std::string("cannot read file: ") + std::strerror(e));
  return content;
}

inline void AtomicOutputs::add(const std::string& path, std::string_view content) {
  auto file = std::make_unique<posegraft::detail::AtomicFile>(path);
  for (const auto& f : files_) {
    const posegraft::detail::WriteTarget &a = f->target(), &b = file->target();
    if ((a.exists && b.exists) ? (a.device == b.device && a.inode == b.inode) : a.path == b.path)
      throw Error(path, 0, "the same file as the output '" + f->path() + "'");
  }
  file->write(content.data(), content.size());
  file->close();
  files_.push_back(std::move(file));
}

inline void AtomicOutputs::commit() {
#if defined(POSEGRAFT_POSIX_FILES)
  // SIGINT, SIGTERM and SIGHUP wait until every rename is done, so that an interrupted
  // run leaves the old set or the new one, never a mix.
  sigset_t interrupting, before;
  sigemptyset(&interrupting);
  sigaddset(&interrupting, SIGINT);
  sigaddset(&interrupting, SIGTERM);
  sigaddset(&interrupting, SIGHUP);
  pthread_sigmask(SIG_BLOCK, &interrupting, &before);
  struct Restore {
    sigset_t mask;
    ~Restore() { pthread_sigmask(SIG_SETMASK, &mask, nullptr); }
  } restore{before};
#endif
  for (auto& f : files_) f->commit();
  files_.clear();
}

inline void write_text_file_atomic(const std::string& path, std::string_view content) {
  AtomicOutputs out;
  out.add(path, content);
  out.commit();
}

inline void clean_up_temp_files_on_signals() {
#if defined(POSEGRAFT_POSIX_FILES)
  for (const int signal_number : {SIGINT, SIGTERM, SIGHUP}) {
    struct sigaction old;
    if (::sigaction(signal_number, nullptr, &old) != 0 || old.sa_handler != SIG_DFL) continue;
    struct sigaction action;
    std::memset(&action, 0, sizeof action);
    action.sa_handler = posegraft::detail::temp_file_signal_handler;
    sigemptyset(&action.sa_mask);
    action.sa_flags = SA_RESETHAND;
    ::sigaction(signal_number, &action, nullptr);
  }
  struct sigaction old;
  if (::sigaction(SIGXFSZ, nullptr, &old) == 0 && old.sa_handler == SIG_DFL) ::signal(SIGXFSZ, SIG_IGN);
#endif
}

}  // namespace posegraft::io
