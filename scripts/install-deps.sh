#!/usr/bin/env bash
# Installs the Debian 12 packages pdamp builds and tests with; installs only what is missing.
# --mpi also installs Open MPI for the MPI build (cmake -DPDAMP_MPI=ON; .ci/run's MPI stage).
set -euo pipefail
# clang-14 and libclang-rt-14-dev: the libFuzzer targets (tests/fuzz, CMakePresets.json "fuzz");
# the sanitizer builds use GCC's own runtimes, which build-essential brings. python3-vtk9: the test
# that reads `simulate --vtk` frames back with VTK (tests/app/vtk_test.py); python3-jsonschema:
# the test of docs/design.schema.json (tests/app/schema_test.py). pybind11-dev,
# python3-dev and python3-numpy: the Python module (python/, docs/python.md). help2man: the man
# page made from pdamp's help (scripts/man-page.sh). lammps: the peer code `pdamp bench --peer
# lammps` compares against, and the test of its per-impact restitution (tests/bench).
pkgs=(build-essential cmake pkg-config libeigen3-dev nlohmann-json3-dev libgtest-dev libgmock-dev
      libcli11-dev libfmt-dev libnlopt-cxx-dev libbenchmark-dev gnuplot-nox clang-14 libclang-rt-14-dev
      clang-format-14 python3-vtk9 python3-jsonschema pybind11-dev python3-dev python3-numpy help2man
      lammps)
# libopenmpi-dev brings mpirun (openmpi-bin); named too, because the tests run it.
[ "${1:-}" = "--mpi" ] && pkgs+=(libopenmpi-dev openmpi-bin)
missing=()
for p in "${pkgs[@]}"; do dpkg -s "$p" >/dev/null 2>&1 || missing+=("$p"); done
if [ ${#missing[@]} -gt 0 ]; then
  SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y --no-install-recommends "${missing[@]}"
fi
