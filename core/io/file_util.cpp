#include <fcntl.h>
#include <unistd.h>

#include <fstream>
#include <sstream>
#include <unistd.h>

#include "core/error.h"
#include "core/io/mesh_io.h"

namespace facerig {

std::string read_file_bytes(const std::filesystem::path& path) {
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) throw Error(path.string(), "", "file does not exist");
  if (std::filesystem::is_directory(path, ec)) throw Error(path.string(), "", "is a folder, not a file");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(path.string(), "", "cannot be opened for reading");
  std::ostringstream ss;
  ss << in.rdbuf();
  if (in.bad()) throw Error(path.string(), "", "read failed");
  return std::move(ss).str();
}

void write_file_atomically(const std::filesystem::path& path, const std::string& bytes) {
  namespace fs = std::filesystem;
  const fs::path dir = path.has_parent_path() ? path.parent_path() : fs::path(".");
  std::error_code ec;
  fs::create_directories(dir, ec);
  const fs::path tmp = dir / ("." + path.filename().string() + ".tmp" + std::to_string(::getpid()));
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) throw Error(path.string(), "", "cannot be opened for writing");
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
