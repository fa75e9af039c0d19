// posegraft/error.hpp -- the one exception type of the setup path.
//
// File readers, table loaders and constructors that validate their input throw
// posegraft::Error. The message always starts with where the problem is
// ("file:line: " when a file and line are known) and then says what was expected.
// Nothing on the per-frame path throws.
#pragma once

#if !defined(__cpp_exceptions) && !defined(__EXCEPTIONS) && !defined(_CPPUNWIND)
#error "posegraft needs C++ exceptions in this translation unit: its setup calls throw posegraft::Error (config.hpp, 'Exceptions')"
#endif

#include <stdexcept>
#include <string>

namespace posegraft {

class Error : public std::runtime_error {
 public:
  /// `file` may be empty (in-memory input); `line` is 1-based, 0 when unknown.
  Error(std::string file, long long line, const std::string& problem)
      : std::runtime_error(format(file, line, problem)), file_(std::move(file)), line_(line) {}

  const std::string& file() const noexcept { return file_; }
  long long line() const noexcept { return line_; }

 private:
  static std::string format(const std::string& file, long long line, const std::string& problem) {
    std::string out;
    if (!file.empty()) out += file;
    if (line > 0) out += (out.empty() ? "line " : ":") + std::to_string(line);
    if (!out.empty()) out += ": ";
    out += problem;
    return out;
  }

  std::string file_;
  long long line_;
};

}  // namespace posegraft
