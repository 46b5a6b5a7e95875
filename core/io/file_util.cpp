#include <fcntl.h>
#include <signal.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <sstream>

#include "core/error.h"
#include "core/io/mesh_io.h"

namespace facerig {

void read_file_bytes(const std::filesystem::path& path, std::string& into) {
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) throw Error(path.string(), "", "file does not exist");
  if (std::filesystem::is_directory(path, ec)) throw Error(path.string(), "", "is a folder, not a file");
  std::ifstream in(path, std::ios::binary | std::ios::ate);
  if (!in) throw Error(path.string(), "", "cannot be opened for reading");
  const std::streamoff size = in.tellg();
  if (size < 0 || !in.seekg(0)) {  // not a plain file (a pipe): read it to its end
    std::ifstream again(path, std::ios::binary);
    std::ostringstream ss;
    ss << again.rdbuf();
    if (again.bad()) throw Error(path.string(), "", "read failed");
    into = std::move(ss).str();
  } else {
    into.resize(static_cast<size_t>(size));
    in.read(into.data(), size);
    if (in.gcount() != size) throw Error(path.string(), "", "read failed: the file changed size while being read");
  }
  if (in.bad()) throw Error(path.string(), "", "read failed");
}

std::string read_file_bytes(const std::filesystem::path& path) {
  std::string bytes;
  read_file_bytes(path, bytes);
  return bytes;
}

std::filesystem::path find_data_dir(const char* env_var, const std::string& name, const std::filesystem::path& probe,
                                    const std::filesystem::path& fallback) {
  namespace fs = std::filesystem;
  if (const char* env = std::getenv(env_var); env && *env) return env;
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (!ec)
    for (const std::string& rel : {"../" + name, "../../" + name, "../share/facerig/" + name}) {
      fs::path p = (exe.parent_path() / rel).lexically_normal();
      if (fs::exists(p / probe, ec)) return p;
    }
  return fallback;
}

std::string read_text_file(const std::filesystem::path& path) {
  std::string s = read_file_bytes(path);
  if (s.size() >= 3 && s.compare(0, 3, "\xEF\xBB\xBF") == 0) s.erase(0, 3);
  return s;
}

namespace {

const char kTmpTag[] = ".facerig-tmp-";

const std::string& host_name() {
  static const std::string h = [] {
    char b[256] = {};
    if (::gethostname(b, sizeof b - 1) != 0 || !b[0]) return std::string("host");
    std::string s(b);
    for (char& c : s)
      if (c == '-' || c == '/') c = '_';
    return s;
  }();
  return h;
}

}  // namespace

std::filesystem::path temporary_path_for(const std::filesystem::path& path) {
  const std::filesystem::path dir = path.has_parent_path() ? path.parent_path() : std::filesystem::path(".");
  return dir / ("." + path.filename().string() + kTmpTag + host_name() + "-" + std::to_string(::getpid()));
}

int remove_stale_temporaries(const std::filesystem::path& dir) {
  namespace fs = std::filesystem;
  std::error_code ec;
  int removed = 0;
  if (!fs::is_directory(dir, ec)) return 0;
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    const std::string n = e.path().filename().string();
    const size_t at = n.rfind(kTmpTag);
    if (n.empty() || n[0] != '.' || at == std::string::npos) continue;
    const std::string tail = n.substr(at + sizeof kTmpTag - 1);  // HOST-PID
    const size_t dash = tail.rfind('-');
    if (dash == std::string::npos || tail.substr(0, dash) != host_name()) continue;
    const std::string pid_text = tail.substr(dash + 1);
    if (pid_text.empty() || pid_text.find_first_not_of("0123456789") != std::string::npos || pid_text.size() > 9) continue;
    const pid_t pid = static_cast<pid_t>(std::stol(pid_text));
    if (::kill(pid, 0) == 0 || errno != ESRCH) continue;  // still running (or not ours to ask)
    if (e.is_regular_file(ec) && fs::remove(e.path(), ec)) ++removed;
  }
  return removed;
}

void write_file_atomically(const std::filesystem::path& path, const std::string& bytes) {
  namespace fs = std::filesystem;
  const fs::path dir = path.has_parent_path() ? path.parent_path() : fs::path(".");
  std::error_code ec;
  fs::create_directories(dir, ec);
  const fs::path tmp = temporary_path_for(path);
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) {
      const int e = errno;
      throw Error(path.string(), "",
                  std::string("cannot be opened for writing (") +
                      (e == ENAMETOOLONG || path.filename().string().size() > 200 ? "file name too long" : std::strerror(e)) + ")");
    }
    out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
    out.flush();
    if (!out) {
      fs::remove(tmp, ec);
      throw Error(path.string(), "", "write failed (disk full?)");
    }
  }
  // On the disk before the rename, so that a crash of the machine, not only of facerig,
  // leaves the old file or the new one.
  if (const int fd = ::open(tmp.c_str(), O_RDONLY); fd >= 0) {
    ::fsync(fd);
    ::close(fd);
  }
  fs::rename(tmp, path, ec);
  if (ec) {
    fs::remove(tmp, ec);
    throw Error(path.string(), "", "cannot move the finished file into place");
  }
}

}  // namespace facerig
