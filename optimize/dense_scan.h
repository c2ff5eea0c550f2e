// A dense scan of R over the container length at fixed particle counts: the reference a search's
// optimum is checked against (docs/optimizer.md, "Checked against dense scans").
//
// At each (count, length) the band maximum of sigma_x is taken from a grid, not a peak search:
// a coarse grid over the band, then grids refined around its top (and around every other local
// maximum of the coarse grid within 5 % of it), each a quarter of the spacing of the last,
// until the spacing is below zeta fn / 10. The narrowest top a damper can leave is the bare
// structure's (half-power half-width zeta fn), whose samples then lose at most 0.5 % to the
// spacing; a damper only widens it. Every frequency runs the same `replicates` seeds with the
// design's own simulation settings (settled windows), and R is the largest seed mean over
// max sigma_x0. The particles of a count take the search's diameter at the mass ratio. Around
// each count's smallest R the lengths are bisected while a neighbour reads more than 1 % above
// it (down to length_resolution), so that the scan read between its lengths is close to the
// truth where an optimum is checked.
#pragma once

#include <atomic>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "exec/runner.h"
#include "sim/design.h"

namespace pdamp::opt {

struct DenseScanOptions {
  std::vector<int> counts;          // empty: the search's candidate counts
  std::vector<double> lengths;      // container lengths [m]; empty: 16 over search.length
  double length_resolution = 5e-4;  // [m]: the refinement around the smallest R stops here
  int replicates = 4;
  int coarse_points = 17;
  int threads = 0;
  const std::atomic<bool>* stop = nullptr;
  Runner* runner = nullptr;
};

struct DenseScanPoint {
  int count = 0;
  double length = 0, diameter = 0, clearance = 0;
  double ratio = 0, ratio_stderr = 0, peak_frequency = 0;
  int frequencies = 0;
  std::string refused;  // the particles cannot be placed: no R
};

struct DenseScanResult {
  std::vector<DenseScanPoint> points;  // count-major, lengths ascending
  DenseScanPoint best;                 // the smallest R
  double sigma_x0_max = 0;
  int runs = 0;
  double wall_seconds = 0;
};

// Throws DesignError (the design's search settings), SimulationError.
DenseScanResult dense_scan(const Design& d, const DenseScanOptions& o);

// The scan at (count, length): R and its standard error linear between its lengths; nullopt
// outside them or at a count it did not scan.
std::optional<DenseScanPoint> scan_at(const DenseScanResult& s, int count, double length);

nlohmann::json to_json(const DenseScanResult& s);
DenseScanResult scan_from_json(const nlohmann::json& j);

}  // namespace pdamp::opt
