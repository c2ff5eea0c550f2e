#include "exec/output.h"

#include <fmt/format.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <stdexcept>

namespace pdamp {

namespace fs = std::filesystem;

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

AtomicFile::AtomicFile(std::string path) : path_(std::move(path)) {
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
  std::error_code ec;
  fs::rename(tmp_, path_, ec);
  if (ec) {
    std::remove(tmp_.c_str());
    throw std::runtime_error(fmt::format("{}: cannot be renamed into place: {}", path_, ec.message()));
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
  fs::rename(tmp_, path_, ec);
  if (ec) throw std::runtime_error(fmt::format("{}: cannot be renamed into place: {}", path_, ec.message()));
  done_ = true;
}

void write_file_atomic(const std::string& path, const std::string& content) {
  AtomicFile f(path);
  f.stream() << content;
  f.commit();
}

}  // namespace pdamp
