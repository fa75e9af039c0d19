// io::write_text_file_atomic and io::AtomicOutputs (docs/reliability.md, "Outputs"):
// only regular files are replaced, symlinks are written through, the mode is kept,
// long names work, and no temporary survives a full disk or a signal.
#include <posegraft/setup/io/text_file.hpp>

#include <catch2/catch.hpp>

#include <algorithm>
#include <csignal>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/sysmacros.h>
#include <sys/wait.h>
#include <unistd.h>

namespace fs = std::filesystem;
using namespace posegraft;

namespace {

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

void put(const fs::path& p, const std::string& text) {
  std::ofstream o(p, std::ios::binary);
  o << text;
}

/// A fresh folder, removed at the end.
struct Scratch {
  fs::path dir;
  Scratch() {
    dir = fs::temp_directory_path() / ("posegraft-text-file-" + std::to_string(std::random_device{}()));
    fs::remove_all(dir);
    fs::create_directories(dir);
  }
  ~Scratch() {
    std::error_code ec;
    fs::remove_all(dir, ec);
  }
  /// The names in the folder, sorted.
  std::vector<std::string> names() const {
    std::vector<std::string> out;
    for (const auto& e : fs::directory_iterator(dir)) out.push_back(e.path().filename().string());
    std::sort(out.begin(), out.end());
    return out;
  }
};

/// Runs `body` in a forked child and returns its wait status.
template <class F>
int in_child(F body) {
  const pid_t pid = ::fork();
  if (pid == 0) {
    body();
    ::_exit(0);
  }
  int status = 0;
  ::waitpid(pid, &status, 0);
  return status;
}

}  // namespace

TEST_CASE("Atomic write refuses to replace a device node, a directory or a FIFO", "[io][atomic]") {
  Scratch s;
  const fs::path device = s.dir / "null-device", folder = s.dir / "folder", fifo = s.dir / "fifo";
  REQUIRE(::mknod(device.c_str(), S_IFCHR | 0666, makedev(1, 3)) == 0);  // what /dev/null is (we run as root)
  fs::create_directory(folder);
  REQUIRE(::mkfifo(fifo.c_str(), 0644) == 0);
  for (const fs::path& p : {device, folder, fifo}) {
    INFO(p);
    CHECK_THROWS_WITH(io::write_text_file_atomic(p.string(), "new content\n"),
                      Catch::StartsWith(p.string()) && Catch::Contains("refusing to replace"));
  }
  struct stat st;
  REQUIRE(::lstat(device.c_str(), &st) == 0);
  CHECK(S_ISCHR(st.st_mode));
  CHECK(fs::is_directory(folder));
  CHECK(fs::is_fifo(fifo));
  CHECK(s.names() == std::vector<std::string>{"fifo", "folder", "null-device"});  // no temporary left
  // A symlink to a device is refused too (the link's target is what would be replaced).
  const fs::path link = s.dir / "link-to-device";
  fs::create_symlink(device, link);
  CHECK_THROWS_WITH(io::write_text_file_atomic(link.string(), "x"), Catch::Contains("refusing to replace a character device"));
  REQUIRE(::lstat(device.c_str(), &st) == 0);
  CHECK(S_ISCHR(st.st_mode));
}

TEST_CASE("Atomic write through a symlink replaces its target and keeps the link", "[io][atomic]") {
  Scratch s;
  fs::create_directory(s.dir / "real");
  const fs::path target = s.dir / "real" / "out.txt", link = s.dir / "out.txt", link2 = s.dir / "link2.txt";
  put(target, "old\n");
  fs::create_symlink(fs::path("real") / "out.txt", link);  // relative, resolved from the link's folder
  fs::create_symlink(link, link2);                         // a chain of two
  io::write_text_file_atomic(link2.string(), "new\n");
  CHECK(fs::is_symlink(link));
  CHECK(fs::is_symlink(link2));
  CHECK(slurp(target) == "new\n");
  // A dangling link: its target is created.
  const fs::path dangling = s.dir / "dangling", absent = s.dir / "real" / "absent.txt";
  fs::create_symlink(absent, dangling);
  io::write_text_file_atomic(dangling.string(), "made\n");
  CHECK(fs::is_symlink(dangling));
  CHECK(slurp(absent) == "made\n");
  CHECK(fs::directory_iterator(s.dir / "real") != fs::directory_iterator());
  std::vector<std::string> real;
  for (const auto& e : fs::directory_iterator(s.dir / "real")) real.push_back(e.path().filename().string());
  std::sort(real.begin(), real.end());
  CHECK(real == std::vector<std::string>{"absent.txt", "out.txt"});
}

TEST_CASE("Atomic write keeps the mode of the replaced file; a new file gets the umask's", "[io][atomic]") {
  Scratch s;
  const fs::path p = s.dir / "out.txt";
  put(p, "old\n");
  REQUIRE(::chmod(p.c_str(), 0640) == 0);
  io::write_text_file_atomic(p.string(), "new\n");
  struct stat st;
  REQUIRE(::stat(p.c_str(), &st) == 0);
  CHECK((st.st_mode & 07777) == 0640);
  REQUIRE(::chmod(p.c_str(), 0604) == 0);
  io::write_text_file_atomic(p.string(), "newer\n");
  REQUIRE(::stat(p.c_str(), &st) == 0);
  CHECK((st.st_mode & 07777) == 0604);
  CHECK(slurp(p) == "newer\n");
  const mode_t mask = ::umask(022);
  const fs::path fresh = s.dir / "fresh.txt";
  io::write_text_file_atomic(fresh.string(), "x");
  ::umask(mask);
  REQUIRE(::stat(fresh.c_str(), &st) == 0);
  CHECK((st.st_mode & 07777) == 0644);
}

TEST_CASE("Atomic write to a name of NAME_MAX characters", "[io][atomic]") {
  Scratch s;
  const long name_max = ::pathconf(s.dir.c_str(), _PC_NAME_MAX);
  REQUIRE(name_max >= 14);
  const fs::path p = s.dir / std::string(static_cast<std::size_t>(name_max), 'n');
  io::write_text_file_atomic(p.string(), "long\n");
  CHECK(slurp(p) == "long\n");
  CHECK(s.names().size() == 1);
}

TEST_CASE("A full disk (file-size limit) leaves the old file and no temporary", "[io][atomic]") {
  Scratch s;
  const fs::path a = s.dir / "a.txt", b = s.dir / "b.txt";
  put(a, "old a\n");
  put(b, "old b\n");
  const std::string small(100, 's'), large(100000, 'l');
  // In a child: files of at most 4 KB (the SIGXFSZ that would kill it is ignored, as
  // clean_up_temp_files_on_signals does, so the write fails with EFBIG).
  const int status = in_child([&] {
    io::clean_up_temp_files_on_signals();
    rlimit limit{4096, 4096};
    ::setrlimit(RLIMIT_FSIZE, &limit);
    try {
      io::AtomicOutputs out;
      out.add(a.string(), small);  // fits
      out.add(b.string(), large);  // does not: nothing may be renamed
      out.commit();
    } catch (const Error& e) {
      const std::string m = e.what();
      ::_exit(m.rfind(b.string(), 0) == 0 && m.find("File too large") != std::string::npos ? 3 : 4);
    }
    ::_exit(5);
  });
  REQUIRE(WIFEXITED(status));
  CHECK(WEXITSTATUS(status) == 3);
  CHECK(slurp(a) == "old a\n");
  CHECK(slurp(b) == "old b\n");
  CHECK(s.names() == std::vector<std::string>{"a.txt", "b.txt"});
}

TEST_CASE("AtomicOutputs renames nothing until every output is written, and refuses one file twice", "[io][atomic]") {
  Scratch s;
  const fs::path a = s.dir / "a.txt", b = s.dir / "b.txt";
  put(a, "old a\n");
  {
    io::AtomicOutputs out;
    out.add(a.string(), "new a\n");
    CHECK(slurp(a) == "old a\n");
    CHECK(s.names().size() == 2);  // a.txt and a's temporary
    CHECK_THROWS_WITH(out.add((s.dir / "." / "a.txt").string(), "other"), Catch::Contains("the same file as the output"));
    fs::create_hard_link(a, b);
    CHECK_THROWS_WITH(out.add(b.string(), "other"), Catch::Contains("the same file as the output"));
    fs::remove(b);
  }  // destroyed without commit: the temporary goes, a.txt stays
  CHECK(slurp(a) == "old a\n");
  CHECK(s.names() == std::vector<std::string>{"a.txt"});
  io::AtomicOutputs out;
  out.add(a.string(), "new a\n");
  out.add(b.string(), "new b\n");
  out.commit();
  CHECK(slurp(a) == "new a\n");
  CHECK(slurp(b) == "new b\n");
  CHECK(s.names() == std::vector<std::string>{"a.txt", "b.txt"});
}

TEST_CASE("SIGTERM and SIGINT during a write remove the temporaries", "[io][atomic]") {
  for (const int signal_number : {SIGTERM, SIGINT}) {
    Scratch s;
    const fs::path a = s.dir / "a.txt", b = s.dir / "b.txt";
    put(a, "old a\n");
    const int status = in_child([&] {
      std::signal(signal_number, SIG_DFL);  // Catch2 handles SIGTERM and SIGINT in the test process
      io::clean_up_temp_files_on_signals();
      io::AtomicOutputs out;
      out.add(a.string(), "new a\n");
      out.add(b.string(), "new b\n");
      ::kill(::getpid(), signal_number);  // the run is interrupted before commit()
      ::_exit(7);
    });
    INFO(signal_number);
    REQUIRE(WIFSIGNALED(status));  // still dies of the signal
    CHECK(WTERMSIG(status) == signal_number);
    CHECK(slurp(a) == "old a\n");
    CHECK(s.names() == std::vector<std::string>{"a.txt"});
  }
}
