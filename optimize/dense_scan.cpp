#include "optimize/dense_scan.h"

#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <map>

#include "optimize/objective.h"
#include "optimize/search_spec.h"
#include "sim/response.h"
#include "sim/run.h"

namespace pdamp::opt {
namespace {

using nlohmann::json;

// A local maximum of the coarse grid within this fraction of the top is refined too: the
// response can have two humps (impact regimes), and the lower one on a coarse grid can be the
// higher one between its samples.
constexpr double kSecondTop = 0.95;
// Lengths are added around a count's smallest R while a neighbour reads more than this
// fraction above it: a third of the 3 % an optimum is held to.
constexpr double kLengthStep = 0.01;

struct Sampled {
  std::map<double, FrequencyResult> at;  // by frequency
  void add(const std::vector<FrequencyResult>& rs) {
    for (const FrequencyResult& r : rs) at[r.frequency] = r;
  }
  double top() const {
    double f = 0, s = -1;
    for (const auto& [fr, r] : at)
      if (r.sigma_x > s) s = r.sigma_x, f = fr;
    return f;
  }
};

DenseScanPoint scan_point(Objective& obj, const Design& d, int count, double length, double diameter,
                          double density, const DenseScanOptions& o, double sigma_x0_max, int& runs) {
  DenseScanPoint sp;
  sp.count = count;
  sp.length = length;
  sp.diameter = diameter;
  sp.clearance = length - diameter;
  const DesignPoint p = obj.rounded({length, count, diameter, density, d.excitation.amplitude});
  if (!obj.placeable(p)) {
    sp.refused = "the particles cannot be placed in the cavity";
    return sp;
  }
  const double lo = d.excitation.band_lo, hi = d.excitation.band_hi, fn = d.structure.natural_frequency;
  const double finest = std::max(d.structure.damping_ratio, 1e-3) * fn / 10;
  Sampled s;
  const std::vector<double> coarse = band_frequencies(d, o.coarse_points);
  s.add(obj.at_frequencies(p, coarse, o.replicates));
  runs += static_cast<int>(coarse.size()) * o.replicates;

  // The tops to refine: the coarse grid's largest and its other local maxima close to it.
  std::vector<double> tops;
  const double best = s.at.at(s.top()).sigma_x;
  for (size_t i = 0; i < coarse.size(); ++i) {
    const double v = s.at.at(coarse[i]).sigma_x;
    const bool left = i == 0 || v >= s.at.at(coarse[i - 1]).sigma_x;
    const bool right = i + 1 == coarse.size() || v >= s.at.at(coarse[i + 1]).sigma_x;
    if (left && right && v >= kSecondTop * best) tops.push_back(coarse[i]);
  }
  const double h0 = coarse.size() > 1 ? coarse[1] - coarse[0] : hi - lo;
  for (double c : tops) {
    Sampled local;
    local.at[c] = s.at.at(c);
    for (double h = h0 / 4; h >= finest / 4; h /= 4) {
      std::vector<double> f;
      for (int j = -3; j <= 3; ++j) {
        const double x = std::clamp(c + j * h, lo, hi);
        if (!s.at.count(x) && std::find(f.begin(), f.end(), x) == f.end()) f.push_back(x);
      }
      std::sort(f.begin(), f.end());
      const std::vector<FrequencyResult> got = obj.at_frequencies(p, f, o.replicates);
      runs += static_cast<int>(f.size()) * o.replicates;
      s.add(got);
      local.add(got);
      c = local.top();
      if (h < finest) break;
    }
  }
  const FrequencyResult& top = s.at.at(s.top());
  sp.ratio = top.sigma_x / sigma_x0_max;
  sp.ratio_stderr = top.sigma_x_stderr / sigma_x0_max;
  sp.peak_frequency = top.frequency;
  sp.frequencies = static_cast<int>(s.at.size());
  return sp;
}

}  // namespace

DenseScanResult dense_scan(const Design& d, const DenseScanOptions& o) {
  const auto t0 = std::chrono::steady_clock::now();
  const SearchSpec spec = read_search_spec(d);
  DenseScanResult res;
  const std::vector<int> counts = o.counts.empty() ? spec.counts : o.counts;
  std::vector<double> lengths = o.lengths;
  if (lengths.empty())
    for (int i = 0; i < 16; ++i)
      lengths.push_back(spec.length.lo + (spec.length.hi - spec.length.lo) * i / 15);
  std::sort(lengths.begin(), lengths.end());
  const double mu = spec.mass_ratio > 0 ? spec.mass_ratio : mass_ratio(d);
  ObjectiveOptions oo;
  oo.threads = o.threads;
  oo.stop = o.stop;
  oo.runner = o.runner;
  Objective obj(d, oo);
  res.sigma_x0_max =
      sigma_x0_band_max(d.excitation.band_lo, d.excitation.band_hi, d.structure.natural_frequency,
                        d.structure.damping_ratio, d.excitation.amplitude)
          .sigma;
  if (spec.material != Material::fixed)
    throw DesignError(
        fmt::format("{}: search.material: a dense scan keeps the material; it must be \"fixed\"", d.source));
  for (int n : counts) {
    const double dp = diameter_for(d, mu, n, spec.density.lo);
    std::vector<DenseScanPoint> line;
    for (double L : lengths)
      line.push_back(scan_point(obj, d, n, L, dp, spec.density.lo, o, res.sigma_x0_max, res.runs));
    // Around the smallest R: midpoints between it and a neighbour that reads more than
    // kLengthStep above it, until none does or they are o.length_resolution apart, so that R
    // read between the scan's lengths is within about that of the truth near the minimum.
    for (;;) {
      const DenseScanPoint* low = nullptr;
      for (const DenseScanPoint& p : line)
        if (p.refused.empty() && (!low || p.ratio < low->ratio)) low = &p;
      if (!low) break;
      const size_t i = static_cast<size_t>(low - line.data());
      std::vector<double> more;
      for (size_t j : {i - 1, i + 1}) {
        if (j >= line.size() || !line[j].refused.empty()) continue;
        if (line[j].ratio <= (1 + kLengthStep) * low->ratio) continue;
        if (std::fabs(line[j].length - low->length) < 2 * o.length_resolution) continue;
        more.push_back(0.5 * (line[j].length + low->length));
      }
      if (more.empty()) break;
      for (double L : more)
        line.push_back(scan_point(obj, d, n, L, dp, spec.density.lo, o, res.sigma_x0_max, res.runs));
      std::sort(line.begin(), line.end(), [](const auto& a, const auto& b) { return a.length < b.length; });
    }
    res.points.insert(res.points.end(), line.begin(), line.end());
  }
  for (const DenseScanPoint& p : res.points)
    if (p.refused.empty() && (res.best.count == 0 || p.ratio < res.best.ratio)) res.best = p;
  res.wall_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return res;
}

std::optional<DenseScanPoint> scan_at(const DenseScanResult& s, int count, double length) {
  const DenseScanPoint* below = nullptr;
  for (const DenseScanPoint& p : s.points) {
    if (p.count != count || !p.refused.empty()) continue;
    if (p.length == length) return p;
    if (p.length < length) {
      below = &p;
    } else {
      if (!below) return std::nullopt;
      const double t = (length - below->length) / (p.length - below->length);
      DenseScanPoint at = p;
      at.length = length;
      at.clearance = length - p.diameter;
      at.ratio = below->ratio + t * (p.ratio - below->ratio);
      at.ratio_stderr = below->ratio_stderr + t * (p.ratio_stderr - below->ratio_stderr);
      return at;
    }
  }
  return std::nullopt;
}

json to_json(const DenseScanResult& s) {
  json pts = json::array();
  auto one = [](const DenseScanPoint& p) {
    json x = {{"count", p.count}, {"length", p.length}, {"diameter", p.diameter}, {"clearance", p.clearance}};
    if (!p.refused.empty()) {
      x["refused"] = p.refused;
    } else {
      x["ratio"] = p.ratio;
      x["ratio_stderr"] = p.ratio_stderr;
      x["peak_frequency_hz"] = p.peak_frequency;
      x["frequencies"] = p.frequencies;
    }
    return x;
  };
  for (const DenseScanPoint& p : s.points) pts.push_back(one(p));
  return {{"points", pts},
          {"best", one(s.best)},
          {"sigma_x0_max", s.sigma_x0_max},
          {"runs", s.runs},
          {"wall_seconds", s.wall_seconds}};
}

DenseScanResult scan_from_json(const json& j) {
  DenseScanResult s;
  auto one = [](const json& x) {
    DenseScanPoint p;
    p.count = x.at("count").get<int>();
    p.length = x.at("length").get<double>();
    p.diameter = x.at("diameter").get<double>();
    p.clearance = x.at("clearance").get<double>();
    if (x.contains("refused")) {
      p.refused = x.at("refused").get<std::string>();
    } else {
      p.ratio = x.at("ratio").get<double>();
      p.ratio_stderr = x.at("ratio_stderr").get<double>();
      p.peak_frequency = x.at("peak_frequency_hz").get<double>();
      p.frequencies = x.at("frequencies").get<int>();
    }
    return p;
  };
  for (const json& x : j.at("points")) s.points.push_back(one(x));
  s.best = one(j.at("best"));
  s.sigma_x0_max = j.at("sigma_x0_max").get<double>();
  s.runs = j.at("runs").get<int>();
  s.wall_seconds = j.at("wall_seconds").get<double>();
  return s;
}

}  // namespace pdamp::opt
