// A run's particles for ParaView: VTK XML PolyData frames and their .pvd collections.
//
// The folder holds, per frame k, particles_K.vtp (the particles as points with their id, cavity,
// radius, velocity and angular velocity) and container_K.vtp (the cavity's edges where the
// structure is at that frame), and particles.pvd and container.pvd, which list the frames with
// their simulated time. ASCII: readable, diffable, and fast enough at 20 frames a period.
// Coordinates as the State holds them: x absolute, y and z in the cavity frame.
#pragma once

#include <string>
#include <vector>

#include "exec/output.h"
#include "sim/model.h"
#include "sim/state.h"

namespace pdamp::opt {

class VtkSeries {
 public:
  // Frames go to a temporary folder beside `folder` (AtomicFolder), renamed into place by commit().
  explicit VtkSeries(const std::string& folder);
  // Writes frame k (k = the frames before it): the particles and the container at s.
  void frame(const Model& m, const State& s);
  // Writes the collections and renames the folder into place. Throws std::runtime_error naming
  // the folder if any frame or the rename failed; destroyed without commit(), nothing is left.
  void commit();
  size_t frames() const { return times_.size(); }

 private:
  AtomicFolder folder_;
  std::vector<double> times_;
  std::string failed_;  // the first file that could not be written
};

}  // namespace pdamp::opt
