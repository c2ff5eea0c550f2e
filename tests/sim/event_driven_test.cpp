// The rigid-impact limit of the DEM against an independent event-driven reference: one
// particle, no gravity, no friction, in a box on the driven structure (paper Eq. 1).
//
// The reference knows nothing of sim/ but the design's numbers. Between impacts the structure
// is a damped linear oscillator under harmonic base excitation, so its motion is closed form
// (steady-state particular solution plus the decaying free motion fitted to the state at the
// last impact), and the particle flies freely. An impact is a two-body collision of particle
// and structure: momentum conserved (the structure's spring and damper forces are finite and
// act for no time), the relative velocity reversed with restitution e. Impacts are found by
// root finding on the gap functions.
#include <fmt/format.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <complex>
#include <numbers>
#include <vector>

#include "sim/run.h"
#include "tests/physics_scene.h"

namespace pdamp {
namespace {

using nlohmann::json;
constexpr double pi = std::numbers::pi;

// ---------------------------------------------------------------------------------------------
// The event-driven reference.

struct ImpactSystem {
  double M = 0, k = 0, c = 0;  // structure
  double a = 0, w = 0;         // base u = a sin(w t)
  double m = 0;                // particle
  double D = 0;                // half clearance: the particle's centre moves in [-D, D] about the box centre
  double e = 0;                // restitution of the particle-structure impact
};

struct Impact {
  double t;
  int wall;   // +1: the wall at +D, -1: at -D
  double vr;  // relative approach speed (> 0)
};

class EventDriven {
 public:
  explicit EventDriven(const ImpactSystem& p) : p_(p) {
    wn_ = std::sqrt(p.k / p.M);
    zeta_ = p.c / (2 * std::sqrt(p.k * p.M));
    wd_ = wn_ * std::sqrt(1 - zeta_ * zeta_);
    const std::complex<double> H =
        std::complex<double>(p.k, p.c * p.w) / std::complex<double>(p.k - p.M * p.w * p.w, p.c * p.w);
    amp_ = p.a * std::abs(H);
    phase_ = std::arg(H);
  }

  // Starts from structure (x, v) and particle (y, u) at time t; y relative to the box centre
  // when x = 0 (i.e. absolute).
  void start(double t, double x, double v, double y, double u) {
    seg_.clear();
    impacts_.clear();
    seg_.push_back({t, x, v, y, u});
  }

  // Advances to t_end, finding every impact.
  void run(double t_end) {
    const double scan = 2 * pi / p_.w / 4000;  // far below the time between impacts
    while (true) {
      const Segment& s = seg_.back();
      // Scan for the first time the relative position leaves [-D, D].
      double ta = s.t, tb = s.t;
      int wall = 0;
      while (tb < t_end) {
        ta = tb;
        tb = std::min(t_end, ta + scan);
        const double z = rel(s, tb);
        if (z > p_.D) wall = 1;
        if (z < -p_.D) wall = -1;
        if (wall) break;
      }
      if (!wall) return;
      // Bisection to the crossing: z(ta) inside, z(tb) outside.
      for (int it = 0; it < 200 && tb - ta > 1e-15 * std::max(1.0, tb); ++it) {
        const double mid = 0.5 * (ta + tb);
        (wall * rel(s, mid) > p_.D ? tb : ta) = mid;
      }
      const double ti = tb;
      const double x = struct_x(s, ti), v = struct_v(s, ti);
      const double u = s.u;
      const double vr = u - v;  // particle relative to the structure
      // Momentum of the pair, and the relative velocity reversed with e.
      const double P = p_.m * u + p_.M * v;
      const double u2 = (P - p_.M * p_.e * vr) / (p_.m + p_.M);
      const double v2 = u2 + p_.e * vr;
      impacts_.push_back({ti, wall, std::fabs(vr)});
      // The particle sits exactly on the wall after the impact.
      seg_.push_back({ti, x, v2, x + wall * p_.D, u2});
      if (impacts_.size() > 200000) {
        ADD_FAILURE() << "the reference chatters (more than 200000 impacts)";
        return;
      }
    }
  }

  // r.m.s. of x over [t0, t1] from `samples` equally spaced samples per excitation period.
  double sigma(double t0, double t1, int samples) const {
    const double h = 2 * pi / p_.w / samples;
    const auto n = static_cast<std::int64_t>(std::llround((t1 - t0) / h));
    double sum = 0;
    size_t k = 0;
    for (std::int64_t j = 1; j <= n; ++j) {
      const double t = t0 + j * h;
      while (k + 1 < seg_.size() && seg_[k + 1].t <= t) ++k;
      const double x = struct_x(seg_[k], t);
      sum += x * x;
    }
    return std::sqrt(sum / static_cast<double>(n));
  }

  const std::vector<Impact>& impacts() const { return impacts_; }

 private:
  struct Segment {
    double t, x, v;  // structure at the segment's start
    double y, u;     // particle
  };

  double xp(double t) const { return amp_ * std::sin(p_.w * t + phase_); }
  double vp(double t) const { return amp_ * p_.w * std::cos(p_.w * t + phase_); }
  // Closed-form motion of the structure from the segment's start: particular + free motion.
  double struct_x(const Segment& s, double t) const {
    const double A = s.x - xp(s.t), B = (s.v - vp(s.t) + zeta_ * wn_ * A) / wd_, tau = t - s.t;
    return xp(t) + std::exp(-zeta_ * wn_ * tau) * (A * std::cos(wd_ * tau) + B * std::sin(wd_ * tau));
  }
  double struct_v(const Segment& s, double t) const {
    const double A = s.x - xp(s.t), B = (s.v - vp(s.t) + zeta_ * wn_ * A) / wd_, tau = t - s.t;
    const double ex = std::exp(-zeta_ * wn_ * tau), co = std::cos(wd_ * tau), si = std::sin(wd_ * tau);
    return vp(t) + ex * ((-zeta_ * wn_ * A + wd_ * B) * co + (-zeta_ * wn_ * B - wd_ * A) * si);
  }
  double rel(const Segment& s, double t) const { return s.y + s.u * (t - s.t) - struct_x(s, t); }

  ImpactSystem p_;
  double wn_ = 0, zeta_ = 0, wd_ = 0, amp_ = 0, phase_ = 0;
  std::vector<Segment> seg_;
  std::vector<Impact> impacts_;
};

// ---------------------------------------------------------------------------------------------
// The scenes.

// The structure: M = 0.5 kg, fn = 10 Hz, base amplitude 1 mm; one 20 mm particle of 50 g (mass
// ratio 0.1), e = 0.75, no gravity, no friction. Without the particle the structure would move
// 25 mm (zeta = 0.02) at resonance, far more than the clearances below: every start ends up
// impacting (docs/model.md section 3 warns of a second, impact-free steady state when the clearance
// exceeds the relative motion; these cases have none, checked below from several starts).
struct Case {
  double zeta;   // structure damping ratio
  double ratio;  // f / fn
  double D;      // half clearance [m]
};

constexpr double kM = 0.5, kFn = 10, kA = 1e-3, kMass = 0.05, kDiam = 0.02, kE = 0.75;

// The DEM's particle-wall dashpot uses the particle's mass (paper Eq. 4), but the impact is a
// two-body one with the reduced mass m M / (m + M): its damping ratio is zeta2 sqrt(1 + m / M)
// and it returns e_eff = 0.7446, not 0.75 (docs/model.md section 2). The reference uses e_eff, so the
// comparison is of the dynamics, not of that modelling choice.
double effective_restitution() {
  const double z = damping_ratio_from_restitution(kE) * std::sqrt(1 + kMass / kM);
  return std::exp(-z * pi / std::sqrt(1 - z * z));
}

ImpactSystem reference_system(const Case& c) {
  ImpactSystem p;
  p.M = kM;
  p.k = kM * std::pow(2 * pi * kFn, 2);
  p.c = 2 * c.zeta * std::sqrt(p.k * kM);
  p.a = kA;
  p.w = 2 * pi * kFn * c.ratio;
  p.m = kMass;
  p.D = c.D;
  p.e = effective_restitution();
  return p;
}

// omega2 / omega_n sets the wall stiffness: k2 = m (ratio omega_n)^2.
Design dem_design(const Case& c, double stiffness_ratio, double periods, double transient) {
  json j = json::parse(R"({
    "structure":  { "mass": 0.5, "natural_frequency": 10.0 },
    "excitation": { "amplitude": 1.0e-3 },
    "container":  { "width": 0.05, "height": 0.05 },
    "particles":  { "count": 1, "diameter": 0.02 },
    "contact":    { "restitution": 0.75, "friction": 0.0, "particle_stiffness": 1.0e5 },
    "gravity": 0.0
  })");
  j["structure"]["damping_ratio"] = c.zeta;
  j["container"]["length"] = kDiam + 2 * c.D;
  j["particles"]["density"] = kMass / (pi * kDiam * kDiam * kDiam / 6);
  j["contact"]["wall_stiffness"] = kMass * std::pow(stiffness_ratio * 2 * pi * kFn, 2);
  j["simulation"] = {{"periods", periods}, {"transient_periods", transient}};
  return design_from_json(j, "<impact damper>");
}

// The DEM from the reference's start: structure at rest at x = 0, particle at rest at the box
// centre (z = 0).
RunResult dem_run(const Case& c, double stiffness_ratio, double periods, double transient) {
  const Design d = dem_design(c, stiffness_ratio, periods, transient);
  const Model m = compile_model(d, c.ratio * kFn);
  State s = initial_state(m, 1);
  s.p[0] = Vec3(0.5 * m.dx, 0.5 * m.dy, 0.5 * m.dz);
  s.vel[0] = Vec3::Zero();
  return run_from(m, s, 1);
}

// Is the reference's motion periodic with two impacts per excitation period, alternating walls,
// after t_from? Times repeat to 1e-9 of a period, speeds to 1e-9; the two impacts of a period
// are half a period apart and equally fast (symmetric) to 1e-6.
bool symmetric_two_impact(const EventDriven& ref, double T, double t_from) {
  std::vector<Impact> late;
  for (const Impact& im : ref.impacts())
    if (im.t > t_from) late.push_back(im);
  if (late.size() < 6) return false;
  for (size_t i = 0; i + 2 < late.size(); ++i) {
    if (late[i].wall == late[i + 1].wall) return false;
    if (std::fabs(late[i + 2].t - late[i].t - T) > 1e-9 * T) return false;
    if (std::fabs(late[i + 2].vr / late[i].vr - 1) > 1e-9) return false;
    // Symmetric: the next impact is half a period later, as fast.
    if (std::fabs(late[i + 1].t - late[i].t - 0.5 * T) > 1e-6 * T) return false;
    if (std::fabs(late[i + 1].vr / late[i].vr - 1) > 1e-6) return false;
  }
  return true;
}

const Case kCases[] = {{0.02, 1.0, 0.010}, {0.05, 1.1, 0.005}};

// The reference itself first: from three different starts (particle at rest at the centre,
// near one wall; particle thrown at the other wall with the structure in its bare steady
// state) it must settle on the same symmetric two-impact periodic motion, with the same sigma.
TEST(EventDriven, ReferenceSettlesOnOnePeriodicMotion) {
  for (const Case& c : kCases) {
    const ImpactSystem p = reference_system(c);
    const double T = 2 * pi / p.w;
    std::vector<double> sig;
    for (int start = 0; start < 3; ++start) {
      EventDriven ref(p);
      if (start == 0) ref.start(0, 0, 0, 0, 0);
      if (start == 1) ref.start(0, 0, 0, 0.9 * c.D, 0);
      if (start == 2) ref.start(0, 0, 0, 0, -1.0);
      ref.run(300 * T);
      EXPECT_TRUE(symmetric_two_impact(ref, T, 250 * T)) << "zeta " << c.zeta << ", start " << start;
      sig.push_back(ref.sigma(250 * T, 300 * T, 2000));
    }
    fmt::print("  reference zeta = {}, f/fn = {}, D = {} m: sigma = {:.6e}, {:.6e}, {:.6e} m\n", c.zeta,
               c.ratio, c.D, sig[0], sig[1], sig[2]);
    EXPECT_NEAR(sig[1] / sig[0], 1.0, 1e-9);
    EXPECT_NEAR(sig[2] / sig[0], 1.0, 1e-9);
  }
}

// The DEM against the reference in the rigid limit. The DEM's wall contact lasts T_c = pi /
// omega with omega = sqrt(k2 (m + M) / (m M)): the impact is spread over T_c instead of being
// instantaneous, an error first order in omega_n / omega2 (T_c is 5e-4 of a period at omega2 =
// 1000 omega_n). So: at omega2 / omega_n = 1000 the DEM must agree within 2 % (measured:
// -0.44 % and -0.12 %), its error must shrink as a first-order one from 300 to 1000 (ratio 3.3;
// accepted 2.5 to 4.5; measured 3.33 and 3.50), and the Richardson extrapolation of the two to
// infinite stiffness must agree with the reference within 0.2 % (measured: 0.0002 % and 0.009 %),
// the rest being the next order and the DEM's time step (e to 0.1 % at 50 steps per contact).
//
// Both start from the same state and are compared over the same window, 40 transient periods
// then 20 measured, so the transient need not have decayed completely (the first case's
// reference sigma over that window differs from its settled value by 2e-4).
TEST(EventDriven, DemAgreesWithTheReferenceInTheRigidLimit) {
  const double periods = 60, transient = 40;
  for (const Case& c : kCases) {
    const ImpactSystem p = reference_system(c);
    const double T = 2 * pi / p.w;
    EventDriven ref(p);
    ref.start(0, 0, 0, 0, 0);
    ref.run(periods * T);
    const double s_ref = ref.sigma(transient * T, periods * T, 2000);

    const RunResult stiff = dem_run(c, 1000, periods, transient);
    const RunResult soft = dem_run(c, 300, periods, transient);
    const double err_stiff = stiff.sigma_x / s_ref - 1, err_soft = soft.sigma_x / s_ref - 1;
    const double s_inf =
        stiff.sigma_x + (stiff.sigma_x - soft.sigma_x) * (1.0 / 1000) / (1.0 / 300 - 1.0 / 1000);
    fmt::print(
        "  zeta = {}, f/fn = {}: reference sigma {:.6e} m; DEM at omega2/omega_n = 300: {:+.3f} %, 1000: "
        "{:+.3f} %, extrapolated: {:+.4f} %; {} x-wall impacts in {} periods\n",
        c.zeta, c.ratio, s_ref, 100 * err_soft, 100 * err_stiff, 100 * (s_inf / s_ref - 1),
        stiff.impacts.useful + stiff.impacts.harmful, periods - transient);
    EXPECT_NEAR(stiff.sigma_x / s_ref, 1.0, 0.02);
    EXPECT_GT(err_soft / err_stiff, 2.5);
    EXPECT_LT(err_soft / err_stiff, 4.5);
    EXPECT_NEAR(s_inf / s_ref, 1.0, 0.002);
    // The same motion: two impacts a period on the x walls (one episode may straddle the
    // window's start).
    const auto impacts = stiff.impacts.useful + stiff.impacts.harmful;
    EXPECT_NEAR(static_cast<double>(impacts), 2 * (periods - transient), 1.0);
  }
}

}  // namespace
}  // namespace pdamp
