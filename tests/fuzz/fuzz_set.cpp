// Fuzz target: the --set PATH=VALUE parser. The input is a list of --set arguments separated
// by NUL bytes (a command-line argument can hold any other byte, a newline included), applied
// to designs/quickstart.json as `pdamp sweep designs/quickstart.json --set A --set B ...` would
// apply them, then validated and compiled (fuzz_common.cpp check_validated).
#include <string_view>
#include <vector>

#include "tests/fuzz/fuzz_common.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, size_t size) {
  pdamp::cli::Common c;
  c.design_path = pdamp::fuzz::source_dir() + "/designs/quickstart.json";
  const std::string_view in(reinterpret_cast<const char*>(data), size);
  for (size_t at = 0; at <= in.size() && c.sets.size() < 16;) {
    size_t end = in.find('\0', at);
    if (end == std::string_view::npos) end = in.size();
    c.sets.emplace_back(in.substr(at, end - at));
    at = end + 1;
  }
  pdamp::fuzz::expect_clean([&] { pdamp::fuzz::check_validated(pdamp::cli::load(c)); });
  return 0;
}
