#include "exec/output.h"

#include <fcntl.h>
#include <fmt/format.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <stdexcept>

namespace pdamp {

namespace fs = std::filesystem;

namespace {

void sync_fd_of(const std::string& path, int flags, const char* what) {
  const int fd = ::open(path.c_str(), flags | O_CLOEXEC);
  if (fd < 0)
    throw std::runtime_error(fmt::format("{}: cannot be opened to sync: {}", path, std::strerror(errno)));
  const int rc = ::fsync(fd);
  const int err = errno;
  ::close(fd);
  if (rc != 0) throw std::runtime_error(fmt::format("{}: {} failed: {}", path, what, std::strerror(err)));
}

std::string directory_of(const std::string& path) {
  const fs::path dir = fs::path(path).parent_path();
  return dir.empty() ? std::string(".") : dir.string();
}

}  // namespace

void sync_file(const std::string& path, const SyncObserver& observe) {
  if (observe) observe("fsync", path);
  sync_fd_of(path, O_RDONLY, "fsync");
}

void sync_directory(const std::string& dir, const SyncObserver& observe) {
  if (observe) observe("fsync-dir", dir);
  sync_fd_of(dir, O_RDONLY | O_DIRECTORY, "fsync of the directory");
}

void durable_rename(const std::string& tmp, const std::string& path, const SyncObserver& observe) {
  sync_file(tmp, observe);
  if (observe) observe("rename", path);
  std::error_code ec;
  fs::rename(tmp, path, ec);
  if (ec) throw std::runtime_error(fmt::format("{}: cannot be renamed into place: {}", path, ec.message()));
  sync_directory(directory_of(path), observe);
}

void check_writable(const std::string& path) {
  if (path.empty()) throw std::runtime_error("output path: empty");
  std::error_code ec;
  if (fs::is_directory(path, ec))
    throw std::runtime_error(fmt::format("{}: is a directory, not a file", path));
  fs::path dir = fs::path(path).parent_path();
  if (dir.empty()) dir = ".";
  if (!fs::is_directory(dir, ec))
    throw std::runtime_error(fmt::format("{}: directory {} does not exist", path, dir.string()));
  if (access(dir.c_str(), W_OK) != 0)
    throw std::runtime_error(fmt::format("{}: directory {} is not writable", path, dir.string()));
}

AtomicFile::AtomicFile(std::string path, SyncObserver observe)
    : path_(std::move(path)), observe_(std::move(observe)) {
  check_writable(path_);
  tmp_ = fmt::format("{}.tmp.{}", path_, static_cast<long>(getpid()));
  out_.open(tmp_, std::ios::binary | std::ios::trunc);
  if (!out_) throw std::runtime_error(fmt::format("{}: cannot be written", path_));
}

AtomicFile::~AtomicFile() {
  if (!done_) {
    out_.close();
    std::remove(tmp_.c_str());
  }
}

void AtomicFile::commit() {
  out_.flush();
  if (!out_) throw std::runtime_error(fmt::format("{}: write failed", path_));
  out_.close();
  if (!out_) throw std::runtime_error(fmt::format("{}: write failed", path_));
  try {
    durable_rename(tmp_, path_, observe_);
  } catch (...) {
    std::remove(tmp_.c_str());
    throw;
  }
  done_ = true;
}

namespace {

// The folder's own name: "out/" and "out/." name the folder "out".
fs::path folder_name(const std::string& path) {
  fs::path p = fs::path(path).lexically_normal();
  if (!p.empty() && !p.has_filename()) p = p.parent_path();
  return p;
}

}  // namespace

void check_new_folder(const std::string& path) {
  if (path.empty()) throw std::runtime_error("output folder: empty");
  const fs::path p = folder_name(path);
  std::error_code ec;
  if (fs::exists(p, ec)) {
    if (!fs::is_directory(p, ec))
      throw std::runtime_error(fmt::format("{}: exists and is not a folder", path));
    if (!fs::is_empty(p, ec) || ec)
      throw std::runtime_error(
          fmt::format("{}: is a folder with files in it; choose another or empty it", path));
  }
  fs::path dir = p.parent_path();
  if (dir.empty()) dir = ".";
  if (!fs::is_directory(dir, ec))
    throw std::runtime_error(fmt::format("{}: directory {} does not exist", path, dir.string()));
  if (access(dir.c_str(), W_OK) != 0)
    throw std::runtime_error(fmt::format("{}: directory {} is not writable", path, dir.string()));
}

AtomicFolder::AtomicFolder(const std::string& path) : path_(folder_name(path).string()) {
  check_new_folder(path_);
  tmp_ = fmt::format("{}.tmp.{}", path_, static_cast<long>(getpid()));
  std::error_code ec;
  fs::remove_all(tmp_, ec);  // a folder of this name is a run of this process id that was killed
  if (!fs::create_directory(tmp_, ec) || ec)
    throw std::runtime_error(fmt::format("{}: cannot be written: {}", path_, ec.message()));
}

AtomicFolder::~AtomicFolder() {
  if (done_) return;
  std::error_code ec;
  fs::remove_all(tmp_, ec);
}

void AtomicFolder::commit() {
  std::error_code ec;
  for (const fs::directory_entry& e : fs::directory_iterator(tmp_, ec))
    if (e.is_regular_file()) sync_file(e.path().string());
  if (ec) throw std::runtime_error(fmt::format("{}: cannot be read back to sync: {}", path_, ec.message()));
  sync_directory(tmp_);
  fs::rename(tmp_, path_, ec);
  if (ec) throw std::runtime_error(fmt::format("{}: cannot be renamed into place: {}", path_, ec.message()));
  sync_directory(directory_of(path_));
  done_ = true;
}

void write_file_atomic(const std::string& path, const std::string& content, const SyncObserver& observe) {
  AtomicFile f(path, observe);
  f.stream() << content;
  f.commit();
}

}  // namespace pdamp
