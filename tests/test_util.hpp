// Helpers shared by the tests: running commands, temporary folders, the default face.
#pragma once

#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <initializer_list>
#include <iterator>
#include <sabiom/core/error.hpp>
#include <sabiom/io/face_io.hpp>
#include <sabiom/io/mediapipe.hpp>
#include <sabiom/tissue/face.hpp>
#include <string>
#include <vector>

namespace sabiom::test {

namespace fs = std::filesystem;

// True in the CI build under AddressSanitizer + UndefinedBehaviorSanitizer, where everything
// runs several times slower: heavy level-3 parts are skipped there.
inline bool sanitizer_build() {
  const char* v = std::getenv("SABIOM_SANITIZER_BUILD");
  return v != nullptr && *v != '\0' && std::string(v) != "0";
}

// "Suite.Name" of the running test, with characters that are awkward in paths replaced.
inline std::string current_test_name() {
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  std::string name = info ? std::string(info->test_suite_name()) + "." + info->name() : "no_test";
  for (char& c : name) {
    if (c == '/' || c == ' ' || c == '<' || c == '>' || c == ',') c = '_';
  }
  return name;
}

// A fresh, empty folder under SABIOM_TEST_TMP, unique to the running test (ctest runs tests in
// parallel processes), with an optional sub-name.
inline fs::path fresh_tmp_dir(const std::string& sub = "") {
  fs::path dir = fs::path(SABIOM_TEST_TMP) / current_test_name();
  if (!sub.empty()) dir /= sub;
  std::error_code ec;
  fs::remove_all(dir, ec);
  fs::create_directories(dir);
  return dir;
}

// Removes the running test's folder under SABIOM_TEST_TMP when it goes out of scope (for tests
// that write large files).
struct TmpDirCleanup {
  TmpDirCleanup() = default;
  TmpDirCleanup(const TmpDirCleanup&) = delete;
  TmpDirCleanup& operator=(const TmpDirCleanup&) = delete;
  ~TmpDirCleanup() {
    std::error_code ec;
    fs::remove_all(fs::path(SABIOM_TEST_TMP) / current_test_name(), ec);
  }
};

inline std::string read_file(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

inline void write_file(const fs::path& path, const std::string& bytes) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  ASSERT_TRUE(out) << "cannot write " << path;
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  ASSERT_TRUE(out) << "cannot write " << path;
}

// Single-quotes `s` for /bin/sh.
inline std::string shell_quote(const std::string& s) {
  std::string q = "'";
  for (char c : s) {
    if (c == '\'') {
      q += "'\\''";
    } else {
      q += c;
    }
  }
  return q + "'";
}

struct CommandResult {
  int exit_code = -1;  // the exit status, or 128 + signal number when killed by a signal
  std::string out;     // stdout
  std::string err;     // stderr
  [[nodiscard]] std::string output() const { return out + err; }
};

// Runs `command` with /bin/sh, capturing stdout and stderr (separately) and the exit code.
inline CommandResult run_command(const std::string& command) {
  static int counter = 0;
  const fs::path dir = fs::path(SABIOM_TEST_TMP) / current_test_name();
  fs::create_directories(dir);
  const fs::path err_file = dir / ("stderr_" + std::to_string(counter++) + ".txt");
  CommandResult r;
  const std::string full = "(" + command + ") 2>" + shell_quote(err_file.string());
  FILE* pipe = popen(full.c_str(), "r");
  if (pipe == nullptr) {
    ADD_FAILURE() << "popen failed for: " << command;
    return r;
  }
  char buf[4096];
  std::size_t got;
  while ((got = std::fread(buf, 1, sizeof buf, pipe)) > 0) r.out.append(buf, got);
  const int status = pclose(pipe);
  if (status == -1) {
    r.exit_code = -1;
  } else if (WIFEXITED(status)) {
    r.exit_code = WEXITSTATUS(status);
  } else if (WIFSIGNALED(status)) {
    r.exit_code = 128 + WTERMSIG(status);
  }
  r.err = read_file(err_file);
  std::error_code ec;
  fs::remove(err_file, ec);
  return r;
}

// The command line of the sabiom binary under test, with `args` appended.
inline std::string cli(const std::string& args) { return shell_quote(SABIOM_CLI) + " " + args; }

// Where the default face asset is found: $SABIOM_FACE_MESH_DIR, else the set-up script's cache.
inline std::string default_face_dir() { return mediapipe::default_package_dir(); }

// The canonical mesh (metres) and the default face (level 0), loaded once per process.
inline const TriMesh& canonical_mesh() {
  static const TriMesh mesh = mediapipe::load_canonical_mesh(default_face_dir());
  return mesh;
}
inline const Face& default_face() {
  static const Face face = load_default_face();
  return face;
}

// scikit-image's astronaut photograph (Debian's python3-skimage), a smiling face.
inline constexpr const char* kAstronaut =
    "/usr/lib/python3/dist-packages/skimage/data/astronaut.png";

// Runs `f` and returns the message of the sabiom::Error it throws; fails the test if it throws
// nothing or something else.
inline std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  } catch (const std::exception& e) {
    ADD_FAILURE() << "expected sabiom::Error, got another exception: " << e.what();
    return "";
  }
  ADD_FAILURE() << "expected sabiom::Error, nothing was thrown";
  return "";
}

// Expects `f` to throw a sabiom::Error whose message contains every one of `needles`.
inline void expect_error(const std::function<void()>& f,
                         std::initializer_list<std::string> needles) {
  const std::string msg = error_of(f);
  for (const std::string& n : needles) {
    EXPECT_NE(msg.find(n), std::string::npos) << "message lacks \"" << n << "\": " << msg;
  }
}

inline bool contains(const std::string& haystack, const std::string& needle) {
  return haystack.find(needle) != std::string::npos;
}

}  // namespace sabiom::test
