#include "report/states.h"

#include <fmt/format.h>

#include <cmath>

namespace pdamp {

nlohmann::json states_json(const SeedStates& s) {
  size_t total = 0;
  for (const SeedGroup& g : s.groups) total += g.seeds.size();
  nlohmann::json groups = nlohmann::json::array();
  for (const SeedGroup& g : s.groups)
    groups.push_back(
        {{"seeds", g.seeds},
         {"share", total > 0 ? static_cast<double>(g.seeds.size()) / static_cast<double>(total) : 0.0},
         {"sigma_x", g.sigma_x},
         {"contact_damping_j", g.contact_damping}});
  return {{"split", s.split},
          {"t", std::isfinite(s.t) ? nlohmann::json(s.t) : nlohmann::json(nullptr)},
          {"threshold", std::isfinite(s.threshold) ? nlohmann::json(s.threshold) : nlohmann::json(nullptr)},
          {"groups", groups}};
}

std::string states_text(const SeedStates& s) {
  if (!s.split || s.groups.size() != 2) return "";
  const size_t total = s.groups[0].seeds.size() + s.groups[1].seeds.size();
  auto one = [&](const SeedGroup& g) {
    return fmt::format("{} of {} at sigma_x {:.4e} m (contact dashpots {:.3g} J)", g.seeds.size(), total,
                       g.sigma_x, g.contact_damping);
  };
  return fmt::format(
      "  STATES    the seeds fall into two states: {}; {}; the mean describes neither (t = {:.3g} against "
      "{:.3g})\n",
      one(s.groups[0]), one(s.groups[1]), s.t, s.threshold);
}

}  // namespace pdamp
