// Small helpers shared by the physics validation tests (special_cases, contact, structure,
// ledger, event_driven): a design built from an inline JSON scene, and a stepper that owns one
// Model and one State so a test can place particles by hand and advance step by step.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <numbers>
#include <string>
#include <utility>

#include "sim/design.h"
#include "sim/integrate.h"
#include "sim/model.h"
#include "sim/state.h"

namespace pdamp::test {

// A validation scene: a still container (structure.fixed), no excitation, one 10 mm steel
// sphere, no gravity, elastic frictionless contacts. `patch` is an RFC 7386 merge patch on top
// (objects merge key by key), so a test states only what it changes.
inline Design scene(const nlohmann::json& patch) {
  nlohmann::json j = nlohmann::json::parse(R"({
    "name": "validation-scene",
    "structure":  { "mass": 1.0, "natural_frequency": 10.0, "damping_ratio": 0.0, "fixed": true },
    "excitation": { "amplitude": 0.0 },
    "container":  { "length": 0.1, "width": 0.1, "height": 0.1 },
    "particles":  { "count": 1, "diameter": 0.01, "density": 7800 },
    "contact":    { "restitution": 1.0, "friction": 0.0,
                    "wall_stiffness": 1.0e5, "particle_stiffness": 1.0e5 },
    "gravity": 0.0,
    "simulation": { "periods": 1, "transient_periods": 0 }
  })");
  j.merge_patch(patch);
  return design_from_json(j, "<scene>");
}

// One Model, one State, stepped by hand. Edit `s` (positions, velocities) and, for scenes the
// design file cannot express (unequal radii, an immobile particle), `m`; then call start().
struct Stepper {
  Model m;
  State s;
  Scratch scratch;
  Powers last;

  explicit Stepper(Model model, std::uint64_t seed = 1) : m(std::move(model)), s(initial_state(m, seed)) {}

  // Forces of the current configuration: needed once after editing the state, before step().
  void start() { prepare(m, s, scratch); }
  void advance() { step(m, s, scratch, nullptr, last); }
};

// Gives every particle a velocity of up to `speed` in each component, from a fixed
// pseudo-random sequence: particles that meet without waiting for the walls to throw them.
inline void throw_particles(State& s, double speed) {
  std::uint64_t z = 12345;
  for (Vec3& v : s.vel)
    for (int a = 0; a < 3; ++a) {
      z = z * 6364136223846793005ULL + 1442695040888963407ULL;
      v[a] = speed * (2.0 * static_cast<double>(z >> 11) / 9007199254740992.0 - 1.0);
    }
}

// Makes particle i immobile (a "stationary particle" of the paper's tests 1 and 3): infinite
// inertia, and a mass so large that the reduced mass of a contact with it is the other
// particle's mass to 1e-12.
inline void make_immobile(Model& m, int i) {
  m.mass[i] = 1e12 * m.mass[i];
  m.inv_mass[i] = 0;
  m.inv_inertia[i] = 0;
  for (int c = 0; c < 3; ++c) m.inv_mass3[3 * i + c] = m.inv_inertia3[3 * i + c] = 0;
}

// Gives particle i radius r and density rho (the design file has one size per damper).
inline void set_particle(Model& m, int i, double r, double rho) {
  const double mass = rho * 4.0 / 3.0 * std::numbers::pi * r * r * r;
  m.radius[i] = r;
  m.mass[i] = mass;
  m.inv_mass[i] = 1 / mass;
  m.inv_inertia[i] = 1 / (0.4 * mass * r * r);
  for (int c = 0; c < 3; ++c) {
    m.inv_mass3[3 * i + c] = m.inv_mass[i];
    m.inv_inertia3[3 * i + c] = m.inv_inertia[i];
  }
  m.wall_damping[i] = 2 * m.zeta_wall * std::sqrt(mass * m.k_wall);
  m.r_max = std::max(m.r_max, r);
}

}  // namespace pdamp::test
