// Fuzz target: the checkpoint journal's reader (exec/runner.h read_journal), as --resume reads
// a file for sweep, optimize, trade, study and the bench's reference extension. The input is the
// file; its header must name the version "fuzz" and the identity "fuzz" (the corpus's valid
// files do), so the fuzzer reaches the records. The contract: a refusal is a std::runtime_error
// of one line that names the file; a read gives records with distinct task keys and results a
// run can give (finite, counts >= 0), and the file as with_journal rewrites it (header and the
// kept lines) reads back to the same records with nothing torn.
#include <set>
#include <string>

#include "exec/runner.h"
#include "tests/fuzz/fuzz_common.h"

namespace {

using namespace pdamp;

constexpr const char* kPath = "fuzz.checkpoint";

void check_result(const RunResult& r) {
  for (double x : {r.frequency, r.sigma_x, r.sigma_x_stderr, r.eme, r.impacts.j_useful, r.impacts.j_harmful,
                   r.excitation_momentum, r.energy.base_work, r.energy.structure_damping,
                   r.energy.contact_damping, r.energy.friction, r.energy.stored_change, r.max_overlap, r.dt,
                   r.window_periods, r.settle_periods, r.wall_seconds})
    fuzz::check_finite(x, "record field");
  for (double x : r.batch_sigma) fuzz::check_finite(x, "batch sigma");
  if (!(r.frequency > 0 && r.dt > 0 && r.window_periods > 0 && r.steps > 0))
    fuzz::finding("a record with no frequency, time step or measurement");
  if (r.sigma_x < 0 || r.sigma_x_stderr < 0 || r.max_overlap < 0 || r.wall_seconds < 0)
    fuzz::finding("a record with a negative sigma_x, stderr, overlap or time");
  if (r.impacts.useful < 0 || r.impacts.harmful < 0 || r.impacts.other_wall < 0 || r.impacts.particle < 0 ||
      r.flown_steps < 0 || r.coarse_steps < 0 || r.coarse_rejected < 0)
    fuzz::finding("a record with a negative count");
}

opt::JournalContents read(const std::string& text) {
  return opt::read_journal(text, kPath, "fuzz", "fuzz");
}

void check(const std::string& text) {
  const opt::JournalContents got = read(text);
  std::set<std::string> keys;
  std::string rewritten = opt::journal_header("fuzz", "fuzz") + '\n';
  for (const opt::JournalRecord& r : got.records) {
    if (!keys.insert(r.key).second) fuzz::finding("two records under one key");
    check_result(r.result);
    rewritten += r.line + '\n';
  }
  const opt::JournalContents again = read(rewritten);
  if (again.torn || again.records.size() != got.records.size())
    fuzz::finding("the rewritten checkpoint does not read back to the records kept");
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    check(text);
  } catch (const std::runtime_error& e) {
    fuzz::check_message(e.what());
    if (std::string(e.what()).rfind(std::string(kPath) + ": ", 0) != 0)
      fuzz::finding(std::string("a refusal that does not start with the file's name: ") + e.what());
  } catch (const std::exception& e) {
    fuzz::finding(std::string("unexpected exception: ") + e.what());
  } catch (...) {
    fuzz::finding("unexpected non-standard exception");
  }
  return 0;
}
