// Output files that never exist half-written: content goes to a temporary file beside the
// target and is renamed into place only when complete.
#pragma once

#include <fstream>
#include <string>

namespace pdamp {

// Writes `content` to `path` atomically. Throws std::runtime_error naming the path.
void write_file_atomic(const std::string& path, const std::string& content);

// A stream to a temporary file beside `path`; commit() renames it into place. Destroyed
// without commit(), it removes the temporary file.
class AtomicFile {
 public:
  explicit AtomicFile(std::string path);
  ~AtomicFile();
  AtomicFile(const AtomicFile&) = delete;
  AtomicFile& operator=(const AtomicFile&) = delete;
  std::ofstream& stream() { return out_; }
  void commit();

 private:
  std::string path_, tmp_;
  std::ofstream out_;
  bool done_ = false;
};

// Checks up front that `path` can be created (its directory exists and is writable), so a
// long run does not fail at the end. Throws std::runtime_error naming the path.
void check_writable(const std::string& path);

// A folder of files written as one output: they go into a temporary folder beside `path`, which
// commit() renames into place. Destroyed without commit(), it removes the temporary folder and
// everything in it. `path` may be absent or an empty folder (check_new_folder), never one with
// files in it: rename(2) replaces only an empty folder, and nobody's files are overwritten.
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
