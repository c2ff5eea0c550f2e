# Google Benchmark micro-benchmarks of the simulator's step (-DPDAMP_BUILD_BENCH=ON). They time
# one leapfrog step of a settled scene, so a change to the force kernel can be measured in
# particle-steps per second without the noise of a whole run. `pdamp bench` measures run time
# against error; these measure the kernel alone.
find_package(benchmark REQUIRED)
add_executable(pdamp_micro micro/step.cpp)
target_link_libraries(pdamp_micro PRIVATE pdamp_sim benchmark::benchmark pdamp_warnings)
target_compile_definitions(pdamp_micro PRIVATE PDAMP_SCENE_DIR="${CMAKE_CURRENT_SOURCE_DIR}")
