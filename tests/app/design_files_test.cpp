// docs/design-files.md against the readers: every key a reader looks up is documented on the
// page, and every key the page documents is one a reader looks up.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <regex>
#include <set>
#include <sstream>
#include <string>

#include "optimize/search_spec.h"
#include "sim/design.h"
#include "tests/cli_run.h"

namespace pdamp {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

// Every first-column `dotted.path` of the page's tables.
std::set<std::string> documented_keys() {
  std::ifstream in(fs::path(PDAMP_SOURCE_DIR) / "docs" / "design-files.md");
  std::set<std::string> keys;
  const std::regex row(R"(^\| `([A-Za-z_][A-Za-z0-9_.]*)` \|)");
  std::smatch m;
  for (std::string line; std::getline(in, line);)
    if (std::regex_search(line, m, row)) keys.insert(m[1]);
  return keys;
}

// The keys the readers look up on `j` (the design's reader and the search section's), less the
// sections: a path that is the prefix of another names a section, not a key.
void add_keys_read(const json& j, std::set<std::string>& out) {
  std::set<std::string> read;
  const Design d = design_from_json(j, "<keys>", &read);
  opt::read_search_spec(d, &read);
  for (const std::string& k : read) {
    const auto next = read.upper_bound(k);
    const bool section = next != read.end() && next->rfind(k + ".", 0) == 0;
    if (!section) out.insert(k);
  }
}

json shipped(const std::string& name) {
  return json::parse(testing::slurp_file(fs::path(PDAMP_SOURCE_DIR) / "designs" / name));
}

// The variants that switch which keys a reader takes: a box, a cylinder, a search over free
// material (diameter and density ranges).
std::set<std::string> keys_read() {
  std::set<std::string> keys;
  const json box = shipped("quickstart.json");
  add_keys_read(box, keys);
  add_keys_read(shipped("saeki2005-fig10.json"), keys);
  json free = box;
  free["search"]["material"] = "free";
  add_keys_read(free, keys);
  return keys;
}

TEST(DesignFiles, ThePageDocumentsEveryKeyTheReadersTake) {
  const std::set<std::string> page = documented_keys(), read = keys_read();
  ASSERT_GT(read.size(), 50u) << "the readers' key log looks empty";
  for (const std::string& k : read)
    EXPECT_TRUE(page.count(k)) << k << ": read but not in docs/design-files.md";
}

TEST(DesignFiles, ThePageDocumentsNoKeyTheReadersReject) {
  const std::set<std::string> page = documented_keys(), read = keys_read();
  ASSERT_GT(page.size(), 50u) << "no key table found in docs/design-files.md";
  for (const std::string& k : page)
    EXPECT_TRUE(read.count(k)) << k << ": in docs/design-files.md but no reader takes it";
}

}  // namespace
}  // namespace pdamp
