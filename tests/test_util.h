// Shared helpers for facerig's GoogleTest suite.
#pragma once
#include <gtest/gtest.h>
#include <fcntl.h>
#include <sys/file.h>
#include <sys/wait.h>
#include <unistd.h>

#include <csignal>

#include <Eigen/Core>
#include <clocale>
#include <filesystem>
#include <fstream>
#include <functional>
#include <locale>
#include <random>
#include <string>

#include "core/capture/camera_rig.h"
#include "core/error.h"
#include "core/face/face_model.h"
#include "core/mesh.h"
#include "tests/test_mesh.h"

namespace facerig::test {

inline std::filesystem::path asset_dir() { return FACERIG_TEST_ASSET_DIR; }
inline std::filesystem::path facerig_exe() { return FACERIG_TEST_EXE; }

// The bundled sample face, its layout and its markers' positions, loaded once per binary.
struct SampleAssets {
  FaceModel model;
  Layout layout;
  MarkerFrame markers;
};
inline const SampleAssets& sample_assets() {
  static const SampleAssets a = [] {
    SampleAssets s{load_face_model(asset_dir() / "ict-face"), read_layout(asset_dir() / "layout.json"), {}};
    s.markers = read_markers(asset_dir() / "sample_markers.csv", s.layout);
    return s;
  }();
  return a;
}

// A folder built once for every test process of this build, for fixtures that take
// seconds (a trained model, a synthetic session): the first process to ask builds it
// under a lock, the others wait and find it; a rebuilt test binary builds it anew. Tests
// read it and write their outputs elsewhere.
inline std::filesystem::path shared_fixture(const std::string& name, const std::function<void(const std::filesystem::path&)>& build) {
  namespace fs = std::filesystem;
  const fs::path dir = fs::path(FACERIG_TEST_OUTPUT_DIR).parent_path() / "shared-fixtures" / name;
  fs::create_directories(dir);
  const fs::path data = dir / "data", stamp = dir / "built-by";
  const std::string self = std::to_string(fs::last_write_time("/proc/self/exe").time_since_epoch().count());
  const int fd = ::open((dir / "lock").c_str(), O_CREAT | O_RDWR, 0644);
  ::flock(fd, LOCK_EX);
  std::string built;
  if (std::ifstream in(stamp); in) std::getline(in, built);
  if (!fs::exists(data) || built != self) {
    fs::remove_all(data);
    fs::remove_all(dir / "building");
    fs::create_directories(dir / "building");
    build(dir / "building");
    if (!::testing::Test::HasFatalFailure()) {  // a failed build leaves nothing to find
      fs::rename(dir / "building", data);
      std::ofstream(stamp) << self << "\n";
    }
  }
  ::flock(fd, LOCK_UN);
  ::close(fd);
  return data;
}

// A fresh empty folder per test, removed afterwards.
class TempDir {
 public:
  TempDir() {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    std::string name = info ? std::string(info->test_suite_name()) + "_" + info->name() : "facerig";
    for (auto& c : name)
      if (c == '/') c = '_';
    static int counter = 0;
    path_ = std::filesystem::temp_directory_path() /
            ("facerig_test_" + name + "_" + std::to_string(::getpid()) + "_" + std::to_string(counter++));
    std::filesystem::remove_all(path_);
    std::filesystem::create_directories(path_);
  }
  ~TempDir() { std::filesystem::remove_all(path_); }
  const std::filesystem::path& path() const { return path_; }
  std::filesystem::path operator/(const std::string& s) const { return path_ / s; }

 private:
  std::filesystem::path path_;
};

// A shell command line's exit status (-1 when it did not exit).
inline int run_shell(const std::string& cmd) {
  const int rc = std::system(cmd.c_str());
  return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
}

inline void write_text(const std::filesystem::path& p, const std::string& s) {
  std::filesystem::create_directories(p.parent_path());
  std::ofstream(p, std::ios::binary) << s;
}

inline std::string read_text(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

// Fails with the first index where A and B differ by more than tol.
template <typename A, typename B>
::testing::AssertionResult assert_near(const Eigen::MatrixBase<A>& a, const Eigen::MatrixBase<B>& b, double tol) {
  if (a.rows() != b.rows() || a.cols() != b.cols())
    return ::testing::AssertionFailure() << "shape " << a.rows() << "x" << a.cols() << " vs " << b.rows() << "x" << b.cols();
  for (Eigen::Index i = 0; i < a.rows(); ++i)
    for (Eigen::Index j = 0; j < a.cols(); ++j)
      if (!(std::abs(double(a(i, j)) - double(b(i, j))) <= tol))
        return ::testing::AssertionFailure() << "at (" << i << "," << j << "): " << a(i, j) << " vs " << b(i, j) << " (tol " << tol << ")";
  return ::testing::AssertionSuccess();
}

// Expects `fn` to throw facerig::Error whose message contains every one of `parts`.
template <typename Fn>
::testing::AssertionResult throws_error(Fn&& fn, const std::vector<std::string>& parts) {
  try {
    fn();
  } catch (const Error& e) {
    const std::string msg = e.what();
    for (const auto& p : parts)
      if (msg.find(p) == std::string::npos) return ::testing::AssertionFailure() << "message '" << msg << "' lacks '" << p << "'";
    return ::testing::AssertionSuccess();
  } catch (const std::exception& e) { return ::testing::AssertionFailure() << "threw a non-facerig exception: " << e.what(); }
  return ::testing::AssertionFailure() << "did not throw";
}

// Sets the C and C++ global locales to a comma-decimal one for the scope (de_DE.UTF-8,
// which scripts/install-deps.sh generates), and back.
struct CommaLocale {
  std::locale old_cpp;
  std::string old_c;
  bool ok = false;
  CommaLocale() {
    old_c = std::setlocale(LC_ALL, nullptr);
    try {
      std::locale::global(std::locale("de_DE.UTF-8"));
      ok = std::setlocale(LC_ALL, "de_DE.UTF-8") != nullptr;
    } catch (const std::runtime_error&) { ok = false; }
  }
  ~CommaLocale() {
    std::locale::global(old_cpp);
    std::setlocale(LC_ALL, old_c.c_str());
  }
};

// Nothing lost: a child process saves with `save(k)` over and over (k counts the saves,
// unique over all rounds) and is killed with SIGKILL at `rounds` different moments; after each kill `check` must find the last good file
// whole (and may throw or fail the test otherwise).
inline void kill_mid_save(int rounds, const std::function<void(int)>& save, const std::function<void()>& check) {
  for (int round = 0; round < rounds; ++round) {
    const pid_t pid = ::fork();
    ASSERT_GE(pid, 0);
    if (pid == 0) {  // the child only saves: a failure ends it, it never goes on with the test
      try {
        for (int k = round * 1000000;; ++k) save(k);  // killed somewhere in here; k is unique
      } catch (...) { ::_exit(3); }
    }
    ::usleep(20000 + 23000 * round);
    ::kill(pid, SIGKILL);
    int status = 0;
    ::waitpid(pid, &status, 0);
    ASSERT_TRUE(WIFSIGNALED(status));
    check();
  }
}

// Four 640 x 512 cameras on an arc 600 mm from a head at (0, 0, -600): the capture
// tests' small rig.
inline CameraRig small_rig() { return ring_rig(4, Vec3(0, 0, -600), Vec3(0, 0, -1), 600, 100, 640, 512, 260); }

}  // namespace facerig::test
