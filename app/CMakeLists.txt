# app/: the command line. The command drivers parse arguments and call the libraries below;
# this is the only folder that links CLI11.
add_library(pdamp_cli STATIC cli_bench.cpp cli_common.cpp cli_help.cpp cli_init.cpp cli_optimize.cpp cli_sim.cpp cli_study.cpp)
target_link_libraries(pdamp_cli PUBLIC pdamp_bench CLI11::CLI11 PRIVATE pdamp_warnings)

add_executable(pdamp main.cpp)
target_link_libraries(pdamp PRIVATE pdamp_cli pdamp_warnings)
if(PDAMP_MPI)
  target_link_libraries(pdamp PRIVATE pdamp_mpi)
  target_compile_definitions(pdamp PRIVATE PDAMP_MPI=1)
endif()
set_target_properties(pdamp PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})
