// The per-impact restitution the bench measures (bench/restitution.h) and the LAMMPS peer's
// side of it (bench/peers/lammps/in.impact): the accuracy pdamp's default step keeps and the step
// at which pdamp is as accurate as LAMMPS.
#include "bench/restitution.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <nlohmann/json.hpp>

#include "bench/peer_lammps.h"
#include "sim/model.h"

namespace pdamp {
namespace {

using bench::ImpactKind;

// The peer's contact: steel spheres of diameter d, k = 1.3e5 N/m, e = 0.75, three a cavity.
Design peer_contact(double d) {
  bench::PeerCase c;
  c.n = 3;
  c.d = d;
  return bench::peer_design(c, bench::PeerOptions{}, 0);
}

// At the default step both kinds return e within the rule's 0.5 %; at twice the step the error
// grows about fourfold (second order), past the tolerance.
TEST(Restitution, TheDefaultStepKeepsBothImpactKindsWithinHalfAPercent) {
  for (double d : {0.003, 0.006}) {
    const Design design = peer_contact(d);
    const double dt = base_time_step(design);
    for (ImpactKind k : {ImpactKind::wall, ImpactKind::pair}) {
      const bench::ImpactError fine = bench::impact_error(design, k);
      const bench::ImpactError coarse = bench::impact_error(design, k, 2 * dt);
      EXPECT_LT(std::fabs(fine.worst), 0.005) << name(k) << " d = " << d;
      EXPECT_GT(std::fabs(coarse.mean), 2.5 * std::fabs(fine.mean)) << name(k) << " d = " << d;
    }
    EXPECT_GT(std::fabs(bench::impact_error(design, ImpactKind::pair, 2 * dt).worst), 0.005);
  }
}

// LAMMPS's gran/hooke/history at the peer's 5 us step has no onset correction and feeds its
// dashpot the half-step velocity: the 3 mm spheres' pair contact lasts 13 of its steps, and its
// worst onset phase is off by percents (measured +3.66 %), against pdamp's 0.5 % at its default.
// The matched step is coarser than the default and no less accurate than LAMMPS on either kind.
TEST(LammpsPeer, ItsImpactErrorsAreMeasuredAndTheMatchedStepIsNoLessAccurate) {
  bench::PeerOptions o;
  o.peer_dir = bench::default_peer_dir();
  const std::string why = bench::peer_unavailable(o);
  if (!why.empty()) GTEST_SKIP() << why;
  const Design design = peer_contact(0.003);
  const bench::ImpactError wall = bench::lammps_impact_error(o, ImpactKind::wall, 0.003);
  const bench::ImpactError pair = bench::lammps_impact_error(o, ImpactKind::pair, 0.003);
  EXPECT_GT(std::fabs(pair.worst), 0.02);
  EXPECT_GT(std::fabs(wall.worst), 0.01);
  const double matched = bench::matched_time_step(design, wall, pair);
  EXPECT_GT(matched, 2 * base_time_step(design));
  EXPECT_LE(std::fabs(bench::impact_error(design, ImpactKind::wall, matched).worst), std::fabs(wall.worst));
  EXPECT_LE(std::fabs(bench::impact_error(design, ImpactKind::pair, matched).worst), std::fabs(pair.worst));
}

}  // namespace
}  // namespace pdamp
