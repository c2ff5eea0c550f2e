// pdamp init: a valid first design from the structure's modal data, the excitation and a mass
// budget, with the particles, the container and the contact stiffness chosen by stated rules.
#include "app/cli_init.h"

#include <fmt/format.h>

#include <cmath>
#include <filesystem>
#include <iostream>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <numbers>

#include "app/cli_common.h"
#include "exec/output.h"
#include "sim/design.h"

namespace pdamp::cli {
namespace {

using nlohmann::json;

struct InitArgs {
  std::string output;
  double frequency = 0, mass = 0, damping = 0, amplitude = 0;
  double mass_ratio = 0.02;
  std::string material = "steel";
  int count = 4;
  double restitution = 0.75, friction = 0.05;
  bool force = false;
};

// Densities of common ball materials [kg/m^3].
const std::map<std::string, double>& materials() {
  static const std::map<std::string, double> m = {{"steel", 7800},    {"lead", 11340},   {"tungsten", 19300},
                                                  {"glass", 2500},    {"acrylic", 1190}, {"rubber", 1100},
                                                  {"aluminium", 2700}};
  return m;
}

// The rules (each a sentence of the design's description):
// - d from the mass ratio: N balls of density rho weigh mu M, d = (6 mu M / (pi N rho))^(1/3).
// - The gap clearance starts at 3 sigma_x0 (sigma_x0 = a / (2 zeta sqrt 2), the bare band peak),
//   near the optimum of the paper's section 4; the search spans 0.5 to 10 sigma_x0 of clearance.
// - The square cross-section holds the balls side by side: ceil(sqrt N) diameters and 10 % play.
// - A contact lasts 1/200 of the natural period, pi sqrt(m / k) = 1 / (200 fn): short against
//   the motion, and about 10^4 steps a period at 50 steps a contact.
json initial_design(const InitArgs& a, const std::string& name) {
  const double rho = materials().at(a.material);
  const int n = a.count;
  const double d = std::cbrt(6 * a.mass_ratio * a.mass / (std::numbers::pi * n * rho));
  const double m = rho * std::numbers::pi / 6 * d * d * d;
  const double s0 = a.amplitude / (2 * a.damping * std::sqrt(2.0));
  const double side = std::ceil(std::sqrt(static_cast<double>(n))) * d * 1.1;
  const double k = m * std::pow(200 * std::numbers::pi * a.frequency, 2);
  const double length = d + 3 * s0;
  const auto round4 = [](double x) { return std::stod(fmt::format("{:.4g}", x)); };
  const std::string description = fmt::format(
      "Written by pdamp init. Structure: M = {} kg, fn = {} Hz, zeta = {}, driven by a = {} m, so the bare "
      "band peak is sigma_x0 = a / (2 zeta sqrt 2) = {:.4g} mm. Damper: {} {} balls (rho = {} kg/m^3) at "
      "mass "
      "ratio {}, so d = (6 mu M / (pi N rho))^(1/3) = {:.4g} mm ({:.4g} g each); a square section of "
      "ceil(sqrt N) diameters and 10 % play ({:.4g} mm); the gap clearance 3 sigma_x0 ({:.4g} mm); contact "
      "stiffness k = m (200 pi fn)^2 = {:.4g} N/m, so a contact lasts 1/200 of the natural period; e = {}, "
      "mu_s = {}. The search: container lengths with 0.5 to 10 sigma_x0 of clearance, counts up to {} at the "
      "mass ratio.",
      a.mass, a.frequency, a.damping, a.amplitude, 1e3 * s0, n, a.material, rho, a.mass_ratio, 1e3 * d,
      1e3 * m, 1e3 * side, 3e3 * s0, k, a.restitution, a.friction, n);
  return {{"name", name},
          {"description", description},
          {"structure", {{"mass", a.mass}, {"natural_frequency", a.frequency}, {"damping_ratio", a.damping}}},
          {"excitation", {{"amplitude", a.amplitude}}},
          {"container", {{"length", round4(length)}, {"width", round4(side)}, {"height", round4(side)}}},
          {"particles", {{"count", n}, {"diameter", round4(d)}, {"density", rho}}},
          {"contact",
           {{"restitution", a.restitution},
            {"friction", a.friction},
            {"wall_stiffness", round4(k)},
            {"particle_stiffness", round4(k)}}},
          {"gravity", 9.81},
          {"simulation",
           {{"periods", 120}, {"transient_periods", 40}, {"seed", 1}, {"replicates", 2}, {"points", 9}}},
          {"search",
           {{"mass_ratio", a.mass_ratio},
            {"material", "fixed"},
            {"length", {round4(d + 0.5 * s0), round4(d + 10 * s0)}},
            {"simulation", {{"periods", 60}, {"transient_periods", 40}, {"replicates", 2}}}}}};
}

int run_init(const InitArgs& a) {
  if (!materials().count(a.material)) {
    std::string known;
    for (const auto& [k, v] : materials()) known += (known.empty() ? "" : ", ") + k;
    throw UsageError(
        fmt::format("--material: unknown material \"{}\" (known: {})", one_line(a.material), known));
  }
  namespace fs = std::filesystem;
  std::error_code ec;
  if (fs::exists(a.output, ec) && !a.force)
    throw UsageError(fmt::format("{}: exists; give --force to replace it", one_line(a.output)));
  check_outputs("", {{"the design", a.output}});
  const std::string name = fs::path(a.output).stem().string();
  const json j = initial_design(a, name.empty() ? "design" : name);
  // The design is read back as any design file is: one that the reader refuses is not written.
  design_from_json(j, a.output);
  write_file_atomic(a.output, j.dump(2) + "\n");
  fmt::print("wrote {}: d = {:.4g} mm, container {:.4g} x {:.4g} x {:.4g} mm; next: pdamp optimize {}\n",
             one_line(a.output), 1e3 * j["particles"]["diameter"].get<double>(),
             1e3 * j["container"]["length"].get<double>(), 1e3 * j["container"]["width"].get<double>(),
             1e3 * j["container"]["height"].get<double>(), one_line(a.output));
  return 0;
}

}  // namespace

void add_init_command(CLI::App& app, std::vector<std::function<int()>>& runners) {
  auto a = std::make_shared<InitArgs>();
  CLI::App* s = app.add_subcommand("init",
                                   "Write a first design from the structure's modal data, e.g. pdamp init "
                                   "floor.json --frequency 5 --mass 200 "
                                   "--damping 0.02 --amplitude 1e-3 --mass-ratio 0.02");
  s->add_option("design", a->output, "The design file to write (JSON)")->required()->check(nonempty);
  s->add_option("--frequency", a->frequency, "Natural frequency fn [Hz]")
      ->required()
      ->check(in_range(1e-3, 1e4));
  s->add_option("--mass", a->mass, "Modal mass M [kg]")->required()->check(in_range(1e-6, 1e9));
  s->add_option("--damping", a->damping, "Damping ratio zeta")->required()->check(in_range(1e-4, 0.5));
  s->add_option("--amplitude", a->amplitude, "Excitation amplitude a [m] (base motion; docs/model.md)")
      ->required()
      ->check(in_range(1e-9, 1.0));
  s->add_option("--mass-ratio", a->mass_ratio, "Particle mass over modal mass (default 0.02)")
      ->check(in_range(1e-4, 1.0));
  s->add_option("--material", a->material,
                "Ball material: steel (default), lead, tungsten, glass, acrylic, "
                "rubber, aluminium");
  s->add_option("--count", a->count, "Balls in the cavity (default 4)")->check(in_range(1, 100000));
  s->add_option("--restitution", a->restitution, "Coefficient of restitution (default 0.75)")
      ->check(in_range(0.01, 1.0));
  s->add_option("--friction", a->friction, "Coefficient of friction (default 0.05)")
      ->check(in_range(0.0, 2.0));
  s->add_flag("--force", a->force, "Replace the file if it exists");
  runners.push_back([s, a] { return s->parsed() ? run_init(*a) : -1; });
}

}  // namespace pdamp::cli
