# exec/: where runs run: the runner and its journal, run limits, atomic output; MPI in a
# library of its own (pdamp_mpi), so pdamp_exec compiles the same with or without MPI.
add_library(pdamp_exec STATIC runner.cpp limits.cpp output.cpp)
target_link_libraries(pdamp_exec PUBLIC pdamp_sim PRIVATE pdamp_warnings)
# Checkpoints name the version that wrote them; another version's are refused.
target_compile_definitions(pdamp_exec PUBLIC PDAMP_VERSION="${PROJECT_VERSION}")
if(PDAMP_MPI)
  find_package(MPI REQUIRED COMPONENTS CXX)
  add_library(pdamp_mpi STATIC mpi.cpp)
  target_link_libraries(pdamp_mpi PUBLIC pdamp_exec MPI::MPI_CXX PRIVATE pdamp_warnings)
endif()
