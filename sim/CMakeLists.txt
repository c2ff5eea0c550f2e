# sim/: the simulator (design, model, state, forces, integration, runs). It includes nothing
# of the other folders.
file(GLOB PDAMP_SIM_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(pdamp_sim STATIC ${PDAMP_SIM_SOURCES})
target_include_directories(pdamp_sim PUBLIC ${PROJECT_SOURCE_DIR})
# No contraction into fused multiply-adds (GCC's default for C++ where the target has FMA, as
# with -march=native): the pair loop's first pass and Kernel::pair must round alike
# (sim/forces.cpp), and results should not depend on the instruction set.
target_compile_options(pdamp_sim PRIVATE -fno-math-errno -ffp-contract=off ${PDAMP_SIM_FLAGS})
target_link_libraries(pdamp_sim PUBLIC Eigen3::Eigen nlohmann_json::nlohmann_json fmt::fmt Threads::Threads
                      PRIVATE pdamp_warnings)
