# The MPI build's tests (PDAMP_MPI=ON), labelled "mpi": the runner under mpirun with several
# ranks, and the commands' outputs compared byte for byte across rank counts and the plain build.
find_package(GTest REQUIRED)
add_executable(pdamp_mpi_tests runner_test.cpp)
target_link_libraries(pdamp_mpi_tests PRIVATE pdamp_opt GTest::gtest pdamp_warnings)

# --oversubscribe: more ranks than this machine has cores (correctness, not speed);
# --allow-run-as-root: CI runs as root.
set(PDAMP_MPIRUN ${MPIEXEC_EXECUTABLE} --oversubscribe --allow-run-as-root)
add_test(NAME mpi.runner COMMAND ${PDAMP_MPIRUN} ${MPIEXEC_NUMPROC_FLAG} 3 $<TARGET_FILE:pdamp_mpi_tests>)
set_tests_properties(mpi.runner PROPERTIES LABELS mpi TIMEOUT 300)

# The same main without PDAMP_MPI, linked with the same objects: the plain pdamp's code path
# (no MPI_Init, local_runner) for the byte-for-byte comparison, without a second full build.
add_executable(pdamp_local ${PROJECT_SOURCE_DIR}/optimize/main.cpp)
target_link_libraries(pdamp_local PRIVATE pdamp_opt pdamp_warnings)
