cmake_minimum_required(VERSION 3.20)
project(pdamp VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(PDAMP_WERROR "Treat warnings as errors" ON)
option(PDAMP_BUILD_TESTS "Build the GoogleTest suite" ON)
option(PDAMP_BUILD_BENCH "Build the Google Benchmark micro-benchmarks" OFF)
# Sanitizers for the whole build (CMakePresets.json: "asan" is address,undefined and GCC's
# float-cast-overflow, "tsan" is thread). A finding aborts the process (-fno-sanitize-recover),
# so a test that trips one fails.
set(PDAMP_SANITIZE "" CACHE STRING "Comma-separated -fsanitize= list for every target (empty: none)")
# Extra compile options for the simulator library alone. The sanitizer presets build everything
# at -Og, which halves the compiler's time on the JSON- and CLI-heavy files, and the simulator's
# loops, where the tests spend their time, at -O1.
set(PDAMP_SIM_FLAGS "" CACHE STRING "Extra compile options for pdamp_sim only (semicolon list)")
# libFuzzer targets (tests/fuzz/); clang only. The GoogleTest suite is not built with them.
option(PDAMP_FUZZ "Build the libFuzzer targets with clang's -fsanitize=fuzzer,address,undefined" OFF)
# MPI scale-out (exec/mpi.h): `mpirun -np N pdamp ...` hands the simulations out to N ranks.
# Off by default, so the plain build needs no MPI; on, it needs Debian's libopenmpi-dev.
option(PDAMP_MPI "Build pdamp against MPI (Open MPI) to run its simulations on several ranks" OFF)

if(PDAMP_SANITIZE)
  add_compile_options(-fsanitize=${PDAMP_SANITIZE} -fno-sanitize-recover=all -fno-omit-frame-pointer)
  add_link_options(-fsanitize=${PDAMP_SANITIZE})
endif()
if(PDAMP_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "PDAMP_FUZZ needs clang (e.g. -DCMAKE_CXX_COMPILER=clang++-14)")
  endif()
  # Every library is instrumented for coverage; only the fuzz executables link libFuzzer's main.
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(nlohmann_json 3.10 REQUIRED)
find_package(fmt REQUIRED)
find_package(CLI11 REQUIRED)
find_package(Threads REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(NLOPT REQUIRED IMPORTED_TARGET nlopt)

# The Python module (python/, `import pdamp`): on by default where Python 3's headers, numpy and
# pybind11 are found (Debian: python3-dev, python3-numpy, pybind11-dev), off in the sanitizer and
# fuzz builds, whose instrumented code a plain python3 cannot load. pybind11 is looked for only
# after Python: without it, pybind11's own fallback search fails the configure.
set(pdamp_python_default OFF)
set(pdamp_python_why "")
if(PDAMP_SANITIZE OR PDAMP_FUZZ)
  set(pdamp_python_why "a sanitizer or fuzz build")
else()
  find_package(Python3 COMPONENTS Interpreter Development.Module NumPy QUIET)
  if(NOT Python3_FOUND)
    set(pdamp_python_why "no python3 with headers and numpy at ${Python3_EXECUTABLE} (-DPython3_EXECUTABLE=/usr/bin/python3 names Debian's)")
  else()
    find_package(pybind11 2.6 CONFIG QUIET)
    if(pybind11_FOUND)
      set(pdamp_python_default ON)
    else()
      set(pdamp_python_why "pybind11 not found (Debian: pybind11-dev)")
    endif()
  endif()
endif()
option(PDAMP_PYTHON "Build the Python module (python/, pybind11)" ${pdamp_python_default})
if(PDAMP_PYTHON)
  if(NOT Python3_FOUND OR NOT pybind11_FOUND)
    message(FATAL_ERROR "PDAMP_PYTHON is on, but ${pdamp_python_why}")
  endif()
  message(STATUS "PDAMP_PYTHON ON: the module for ${Python3_EXECUTABLE} ${Python3_VERSION}")
  # A Python extension is a shared object: the static libraries it links need position-independent
  # code. -fno-semantic-interposition spares the simulator's loops what -fPIC alone costs: a file's
  # global functions stay inlinable within it, as nothing interposes them.
  set(CMAKE_POSITION_INDEPENDENT_CODE ON)
  add_compile_options(-fno-semantic-interposition)
elseif(pdamp_python_why)
  message(STATUS "PDAMP_PYTHON OFF: ${pdamp_python_why}")
else()
  message(STATUS "PDAMP_PYTHON OFF")
endif()

add_library(pdamp_warnings INTERFACE)
target_compile_options(pdamp_warnings INTERFACE -Wall -Wextra -Wpedantic $<$<BOOL:${PDAMP_WERROR}>:-Werror>)

# One library per folder, stacked one way: sim <- exec <- optimize <- report <- bench <- app.
# Each folder's CMakeLists.txt says what its library holds.
add_subdirectory(sim)
add_subdirectory(exec)
add_subdirectory(optimize)
add_subdirectory(report)
add_subdirectory(bench)
add_subdirectory(app)
if(PDAMP_PYTHON)
  add_subdirectory(python)
endif()

# Installed: the binary, and under share/pdamp the designs, the studies and the bench's scenes,
# references and peer inputs, which an installed pdamp finds beside its bin/ folder.
include(GNUInstallDirs)
install(TARGETS pdamp RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(DIRECTORY designs studies DESTINATION ${CMAKE_INSTALL_DATADIR}/pdamp)
install(DIRECTORY bench/scenes bench/reference bench/peers DESTINATION ${CMAKE_INSTALL_DATADIR}/pdamp/bench
        PATTERN "*.checkpoint" EXCLUDE)
install(FILES README.md DESTINATION ${CMAKE_INSTALL_DOCDIR})

# The bash completion and (with help2man) the man page pdamp(1), both made from pdamp's own help
# after each link, so they cannot go stale. Not in the MPI build, whose binary runs under mpirun.
if(NOT PDAMP_MPI)
  add_custom_command(OUTPUT ${PROJECT_BINARY_DIR}/pdamp.bash
                     COMMAND sh -c "'$<TARGET_FILE:pdamp>' completion bash > '${PROJECT_BINARY_DIR}/pdamp.bash'"
                     DEPENDS pdamp VERBATIM)
  set(pdamp_help_outputs ${PROJECT_BINARY_DIR}/pdamp.bash)
  install(FILES ${PROJECT_BINARY_DIR}/pdamp.bash DESTINATION ${CMAKE_INSTALL_DATADIR}/bash-completion/completions
          RENAME pdamp)
  find_program(PDAMP_HELP2MAN help2man)
  if(PDAMP_HELP2MAN)
    add_custom_command(OUTPUT ${PROJECT_BINARY_DIR}/pdamp.1
                       COMMAND sh ${PROJECT_SOURCE_DIR}/scripts/man-page.sh $<TARGET_FILE:pdamp> ${PROJECT_BINARY_DIR}/pdamp.1
                       DEPENDS pdamp ${PROJECT_SOURCE_DIR}/scripts/man-page.sh VERBATIM)
    list(APPEND pdamp_help_outputs ${PROJECT_BINARY_DIR}/pdamp.1)
    install(FILES ${PROJECT_BINARY_DIR}/pdamp.1 DESTINATION ${CMAKE_INSTALL_MANDIR}/man1)
  else()
    message(STATUS "No help2man: the man page pdamp(1) is not built (Debian: help2man)")
  endif()
  add_custom_target(pdamp_help ALL DEPENDS ${pdamp_help_outputs})
endif()
install(DIRECTORY docs/ DESTINATION ${CMAKE_INSTALL_DOCDIR})

# `cpack -G DEB` in the build folder: a Debian package with its library dependencies found by
# dpkg-shlibdeps.
set(CPACK_PACKAGE_NAME pdamp)
set(CPACK_PACKAGE_VENDOR "pdamp")
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY "Particle-damper simulation and design optimisation")
set(CPACK_PACKAGE_CONTACT "pdamp developers <pdamp@localhost>")
set(CPACK_GENERATOR DEB)
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)
set(CPACK_DEBIAN_PACKAGE_SHLIBDEPS ON)
set(CPACK_DEBIAN_PACKAGE_SUGGESTS "gnuplot")
set(CPACK_DEBIAN_PACKAGE_SECTION science)
include(CPack)

if(PDAMP_FUZZ)
  add_subdirectory(tests/fuzz)
elseif(PDAMP_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
  if(PDAMP_MPI)
    add_subdirectory(tests/mpi)
  endif()
endif()
