// Output files that never exist half-written and survive a power cut once reported: content goes
// to a temporary file beside the target, which is fsync'ed, renamed into place, and whose
// directory is fsync'ed (without that last step the rename itself may be lost).
#pragma once

#include <fstream>
#include <functional>
#include <string>
#include <string_view>

namespace pdamp {

// Told each step of a durable commit as it is taken: "fsync" (a file, by path), "rename" (the
// temporary, to `path`), "fsync-dir" (the directory holding `path`). For tests of the order.
using SyncObserver = std::function<void(std::string_view step, const std::string& path)>;

// fsync(2) of the file at `path` (data and size), and of a directory. Throw std::runtime_error
// naming the path.
void sync_file(const std::string& path, const SyncObserver& observe = {});
void sync_directory(const std::string& dir, const SyncObserver& observe = {});

// The durable rename: fsync `tmp`, rename it to `path`, fsync the directory of `path`.
void durable_rename(const std::string& tmp, const std::string& path, const SyncObserver& observe = {});

// Writes `content` to `path` atomically and durably. Throws std::runtime_error naming the path.
void write_file_atomic(const std::string& path, const std::string& content, const SyncObserver& observe = {});

// A stream to a temporary file beside `path`; commit() makes it durable and renames it into
// place. Destroyed without commit(), it removes the temporary file.
class AtomicFile {
 public:
  explicit AtomicFile(std::string path, SyncObserver observe = {});
  ~AtomicFile();
  AtomicFile(const AtomicFile&) = delete;
  AtomicFile& operator=(const AtomicFile&) = delete;
  std::ofstream& stream() { return out_; }
  void commit();

 private:
  std::string path_, tmp_;
  std::ofstream out_;
  SyncObserver observe_;
  bool done_ = false;
};

// Checks up front that `path` can be created (its directory exists and is writable), so a
// long run does not fail at the end. Throws std::runtime_error naming the path.
void check_writable(const std::string& path);

// A folder of files written as one output: they go into a temporary folder beside `path`, which
// commit() makes durable (every file, then the folder) and renames into place. Destroyed without commit(), it
// removes the temporary folder and everything in it. `path` may be absent or an empty folder
// (check_new_folder), never one with files in it: rename(2) replaces only an empty folder, and nobody's files
// are overwritten.
class AtomicFolder {
 public:
  explicit AtomicFolder(const std::string& path);
  ~AtomicFolder();
  AtomicFolder(const AtomicFolder&) = delete;
  AtomicFolder& operator=(const AtomicFolder&) = delete;
  const std::string& path() const { return path_; }
  const std::string& tmp() const { return tmp_; }  // where the files go until commit()
  void commit();

 private:
  std::string path_, tmp_;
  bool done_ = false;
};

// Checks up front that the folder `path` can be made: its parent exists and is writable, and
// `path` is absent or an empty folder. Throws std::runtime_error naming the path.
void check_new_folder(const std::string& path);

}  // namespace pdamp
