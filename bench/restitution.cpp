#include "bench/restitution.h"

#include <cmath>
#include <stdexcept>

#include "sim/integrate.h"
#include "sim/model.h"
#include "sim/state.h"

namespace pdamp::bench {

const char* name(ImpactKind k) {
  return k == ImpactKind::wall ? "wall" : "pair";
}

const std::vector<double>& impact_phases() {
  // Exactly 0 is left out: an onset within rounding of a step boundary is a coin toss between
  // the two sides in the onset correction (sim/forces.cpp, dashpot_weight).
  static const std::vector<double> phases = {0.0625, 0.1875, 0.3125, 0.4375, 0.5625, 0.6875, 0.8125, 0.9375};
  return phases;
}

namespace {

// The returned restitution of one impact: separation speed over approach speed, read one step
// after the overlap has returned to zero (that step carries the dashpot's tail).
double one_impact(const Design& scene, ImpactKind kind, double phase) {
  Model m = compile_model(scene, 1.0);
  State s = initial_state(m, 1);
  Scratch scratch;
  Powers last;
  const double v0 = 0.5, r = m.radius[0], mid = 0.5 * m.dx;
  const double gap = (10 + phase) * v0 * m.dt;
  for (int i = 0; i < m.n; ++i) {
    s.vel[i].setZero();
    s.spin[i].setZero();
  }
  if (kind == ImpactKind::wall) {
    s.p[0] = Vec3(r + gap, mid, mid);
    s.vel[0] = Vec3(-v0, 0, 0);
  } else {
    s.p[0] = Vec3(mid - r - 0.5 * gap, mid, mid);
    s.p[1] = Vec3(mid + r + 0.5 * gap, mid, mid);
    s.vel[0] = Vec3(0.5 * v0, 0, 0);
    s.vel[1] = Vec3(-0.5 * v0, 0, 0);
  }
  auto overlap = [&] { return kind == ImpactKind::wall ? r - s.p[0].x() : 2 * r - (s.p[1] - s.p[0]).norm(); };
  prepare(m, s, scratch);
  bool touched = false;
  // The impact lasts half a damped period; a hundred contact durations is far beyond it.
  const auto limit = static_cast<std::int64_t>(100 * m.contact_duration / m.dt) + 100;
  for (std::int64_t k = 0; k < limit; ++k) {
    step(m, s, scratch, nullptr, last);
    const double delta = overlap();
    if (delta > 0) touched = true;
    if (touched && delta <= 0) {
      step(m, s, scratch, nullptr, last);
      return kind == ImpactKind::wall ? s.vel[0].x() / v0 : (s.vel[1].x() - s.vel[0].x()) / v0;
    }
  }
  throw std::runtime_error("impact_error: the impact did not end");
}

}  // namespace

ImpactError impact_error(const Design& d, ImpactKind kind, double time_step) {
  Design scene = d;
  scene.structure.fixed = true;
  scene.excitation.amplitude = 0;
  scene.gravity = 0;
  scene.container.shape = ContainerShape::box;
  scene.container.units = 1;
  scene.container.length = scene.container.width = scene.container.height = 20 * d.particles.diameter;
  scene.particles.count = kind == ImpactKind::wall ? 1 : 2;
  scene.contact.wall_friction = scene.contact.particle_friction = 0;
  scene.simulation.integrator = d.simulation.integrator;
  scene.simulation.time_step = time_step > 0 ? time_step : base_time_step(d);
  scene.simulation.free_flight = false;
  scene.simulation.rest_steps = 1;
  const double e = kind == ImpactKind::wall ? d.contact.wall_restitution : d.contact.particle_restitution;
  return over_phases(e, [&](double ph) { return one_impact(scene, kind, ph); });
}

ImpactError over_phases(double e, const std::function<double(double phase)>& returned) {
  ImpactError out;
  for (double ph : impact_phases()) {
    const double err = returned(ph) / e - 1;
    if (std::fabs(err) > std::fabs(out.worst)) out.worst = err;
    out.mean += err / static_cast<double>(impact_phases().size());
  }
  return out;
}

}  // namespace pdamp::bench
