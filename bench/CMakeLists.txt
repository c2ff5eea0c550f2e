# bench/: the harness beside the product: solver configurations, references, timed evaluations
# against them, the LAMMPS peer, the stress sweep; its scenes (scenes/), references
# (reference/) and the peer's inputs (peers/lammps/). The product's libraries never include it.
file(GLOB PDAMP_BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(pdamp_bench STATIC ${PDAMP_BENCH_SOURCES})
target_link_libraries(pdamp_bench PUBLIC pdamp_report PRIVATE pdamp_warnings)
target_compile_definitions(pdamp_bench PRIVATE PDAMP_BENCH_DIR="${CMAKE_CURRENT_SOURCE_DIR}")

# Google Benchmark micro-benchmarks of the simulator's step (-DPDAMP_BUILD_BENCH=ON). They time
# one leapfrog step of a settled scene, so a change to the force kernel can be measured in
# particle-steps per second without the noise of a whole run. `pdamp bench` measures run time
# against error; these measure the kernel alone.
if(PDAMP_BUILD_BENCH)
  find_package(benchmark REQUIRED)
  add_executable(pdamp_micro micro/step.cpp)
  target_link_libraries(pdamp_micro PRIVATE pdamp_sim benchmark::benchmark pdamp_warnings)
  target_compile_definitions(pdamp_micro PRIVATE PDAMP_SCENE_DIR="${CMAKE_CURRENT_SOURCE_DIR}/scenes")
endif()
