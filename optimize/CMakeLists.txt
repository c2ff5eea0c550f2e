# optimize/: the noisy objective, the peak search, the NLopt search, robustness margins, the
# trade study over mass ratios and the grid study.
file(GLOB PDAMP_OPTIMIZE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(pdamp_optimize STATIC ${PDAMP_OPTIMIZE_SOURCES})
target_link_libraries(pdamp_optimize PUBLIC pdamp_exec PkgConfig::NLOPT PRIVATE pdamp_warnings)
