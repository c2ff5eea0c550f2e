#include "report/vtk.h"

#include <fmt/format.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <stdexcept>

namespace pdamp::opt {
namespace {

namespace fs = std::filesystem;

// A cylinder's circles as polygons of this many sides: within 0.12 % of the radius.
constexpr int kCircleSides = 64;

using Out = std::back_insert_iterator<std::string>;

// Numbers as fmt writes them by default: the shortest text that reads back to the same double.
void open_file(Out o, double t) {
  fmt::format_to(o,
                 "<?xml version=\"1.0\"?>\n"
                 "<VTKFile type=\"PolyData\" version=\"1.0\" byte_order=\"LittleEndian\" "
                 "header_type=\"UInt64\">\n<PolyData>\n"
                 "<FieldData>\n<DataArray type=\"Float64\" Name=\"TimeValue\" NumberOfTuples=\"1\" "
                 "format=\"ascii\">{}</DataArray>\n</FieldData>\n",
                 t);
}

void close_file(Out o) {
  fmt::format_to(o, "</Piece>\n</PolyData>\n</VTKFile>\n");
}

void begin_array(Out o, const char* type, const char* name, int components) {
  fmt::format_to(o, "<DataArray type=\"{}\"", type);
  if (name) fmt::format_to(o, " Name=\"{}\"", name);
  if (components > 1) fmt::format_to(o, " NumberOfComponents=\"{}\"", components);
  fmt::format_to(o, " format=\"ascii\">\n");
}

void end_array(Out o) {
  fmt::format_to(o, "</DataArray>\n");
}

void vectors(Out o, const char* name, const std::vector<Vec3>& v) {
  begin_array(o, "Float64", name, 3);
  for (const Vec3& e : v) fmt::format_to(o, "{} {} {}\n", e.x(), e.y(), e.z());
  end_array(o);
}

// Cells of a polydata section (Verts, Lines): their point indices and each cell's end offset.
void cells(Out o, const char* section, const std::vector<std::vector<int>>& c) {
  fmt::format_to(o, "<{}>\n", section);
  begin_array(o, "Int64", "connectivity", 1);
  for (const auto& cell : c) fmt::format_to(o, "{}\n", fmt::join(cell, " "));
  end_array(o);
  begin_array(o, "Int64", "offsets", 1);
  size_t end = 0;
  for (const auto& cell : c) fmt::format_to(o, "{}\n", end += cell.size());
  end_array(o);
  fmt::format_to(o, "</{}>\n", section);
}

std::string particles_file(const Model& m, const State& s) {
  std::string text;
  Out o(text);
  open_file(o, s.t);
  fmt::format_to(o, "<Piece NumberOfPoints=\"{}\" NumberOfVerts=\"{}\">\n", m.n, m.n);
  fmt::format_to(o, "<PointData Scalars=\"radius\" Vectors=\"velocity\">\n");
  begin_array(o, "Int32", "id", 1);  // 1-based, as the LAMMPS dump's id
  for (int i = 0; i < m.n; ++i) fmt::format_to(o, "{}\n", i + 1);
  end_array(o);
  begin_array(o, "Int32", "unit", 1);  // the cavity, 0-based; all cavities share one frame
  for (int i = 0; i < m.n; ++i) fmt::format_to(o, "{}\n", m.unit[i]);
  end_array(o);
  begin_array(o, "Float64", "radius", 1);
  for (int i = 0; i < m.n; ++i) fmt::format_to(o, "{}\n", m.radius[i]);
  end_array(o);
  vectors(o, "velocity", s.vel);
  vectors(o, "angular_velocity", s.spin);
  fmt::format_to(o, "</PointData>\n<Points>\n");
  vectors(o, nullptr, s.p);
  fmt::format_to(o, "</Points>\n");
  // One vertex cell a particle, so that every representation (Points, Point Gaussian) draws it.
  std::vector<std::vector<int>> verts(m.n);
  for (int i = 0; i < m.n; ++i) verts[i] = {i};
  cells(o, "Verts", verts);
  close_file(o);
  return text;
}

// The cavity's edges with the structure at s.x: a box's twelve, or a cylinder's floor and roof
// circles and four vertical lines.
std::string container_file(const Model& m, const State& s) {
  std::vector<Vec3> pts;
  std::vector<std::vector<int>> lines;
  if (m.shape == ContainerShape::cylinder) {
    const double R = 0.5 * m.dx;
    for (double z : {0.0, m.dz})
      for (int k = 0; k < kCircleSides; ++k) {
        const double a = 2 * M_PI * k / kCircleSides;
        pts.emplace_back(s.x + R + R * std::cos(a), R + R * std::sin(a), z);
      }
    for (int ring = 0; ring < 2; ++ring) {
      std::vector<int> loop;
      for (int k = 0; k <= kCircleSides; ++k) loop.push_back(ring * kCircleSides + k % kCircleSides);
      lines.push_back(loop);
    }
    for (int k = 0; k < kCircleSides; k += kCircleSides / 4) lines.push_back({k, kCircleSides + k});
  } else {
    for (int c = 0; c < 8; ++c)  // corner c: bit 0 x, bit 1 y, bit 2 z at the far side
      pts.emplace_back(s.x + (c & 1 ? m.dx : 0.0), c & 2 ? m.dy : 0.0, c & 4 ? m.dz : 0.0);
    for (int c = 0; c < 8; ++c)
      for (int bit : {1, 2, 4})
        if (!(c & bit)) lines.push_back({c, c | bit});
  }
  std::string text;
  Out o(text);
  open_file(o, s.t);
  fmt::format_to(o, "<Piece NumberOfPoints=\"{}\" NumberOfLines=\"{}\">\n<Points>\n", pts.size(),
                 lines.size());
  vectors(o, nullptr, pts);
  fmt::format_to(o, "</Points>\n");
  cells(o, "Lines", lines);
  close_file(o);
  return text;
}

std::string frame_name(const char* what, size_t k) {
  return fmt::format("{}_{:06d}.vtp", what, k);
}

std::string collection(const char* what, const std::vector<double>& times) {
  std::string text =
      "<?xml version=\"1.0\"?>\n"
      "<VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">\n<Collection>\n";
  Out o(text);
  for (size_t k = 0; k < times.size(); ++k)
    fmt::format_to(o, "<DataSet timestep=\"{}\" group=\"\" part=\"0\" file=\"{}\"/>\n", times[k],
                   frame_name(what, k));
  fmt::format_to(o, "</Collection>\n</VTKFile>\n");
  return text;
}

}  // namespace

VtkSeries::VtkSeries(const std::string& folder) : folder_(folder) {}

void VtkSeries::frame(const Model& m, const State& s) {
  if (!failed_.empty()) return;  // reported by commit(): a watcher does not throw inside the run
  const size_t k = times_.size();
  times_.push_back(s.t);
  for (const auto& [what, text] :
       {std::pair{"particles", particles_file(m, s)}, std::pair{"container", container_file(m, s)}}) {
    const fs::path p = fs::path(folder_.tmp()) / frame_name(what, k);
    std::ofstream out(p, std::ios::binary | std::ios::trunc);
    out << text;
    out.close();
    if (!out) {
      failed_ = p.filename().string();
      return;
    }
  }
}

void VtkSeries::commit() {
  if (!failed_.empty())
    throw std::runtime_error(fmt::format("{}: {} could not be written", folder_.path(), failed_));
  for (const char* what : {"particles", "container"}) {
    std::ofstream out(fs::path(folder_.tmp()) / fmt::format("{}.pvd", what),
                      std::ios::binary | std::ios::trunc);
    out << collection(what, times_);
    out.close();
    if (!out) throw std::runtime_error(fmt::format("{}: {}.pvd could not be written", folder_.path(), what));
  }
  folder_.commit();
}

}  // namespace pdamp::opt
