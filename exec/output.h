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

}  // namespace pdamp
