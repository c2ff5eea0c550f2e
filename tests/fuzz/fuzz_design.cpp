// Fuzz target: the design-file reader with validation. The input is a design file, read from
// a path as `pdamp` reads it (cli::load: strict JSON, duplicate keys, validation), then taken
// as far as the CLI takes a design before a run (fuzz_common.cpp check_validated).
#include "tests/fuzz/fuzz_common.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, size_t size) {
  static pdamp::fuzz::MemFile file;
  pdamp::cli::Common c;
  c.design_path = file.write(data, size);
  pdamp::fuzz::expect_clean([&] { pdamp::fuzz::check_validated(pdamp::cli::load(c)); });
  return 0;
}
