# The MPI build's tests (PDAMP_MPI=ON), labelled "mpi": the runner under mpirun with several
# ranks, and the commands' outputs compared byte for byte across rank counts and the plain build.
find_package(GTest REQUIRED)
add_executable(pdamp_mpi_tests runner_test.cpp)
target_link_libraries(pdamp_mpi_tests PRIVATE pdamp_mpi GTest::gtest pdamp_warnings)

# --oversubscribe: more ranks than this machine has cores (correctness, not speed);
# --allow-run-as-root: CI runs as root.
set(PDAMP_MPIRUN ${MPIEXEC_EXECUTABLE} --oversubscribe --allow-run-as-root)
add_test(NAME mpi.runner COMMAND ${PDAMP_MPIRUN} ${MPIEXEC_NUMPROC_FLAG} 3 $<TARGET_FILE:pdamp_mpi_tests>)
set_tests_properties(mpi.runner PROPERTIES LABELS mpi TIMEOUT 300)
string(JOIN " " PDAMP_MPIRUN_LINE ${PDAMP_MPIRUN})  # one argument for the scripts

# The same main without PDAMP_MPI, linked with the same objects: the plain pdamp's code path
# (no MPI_Init, local_runner) for the byte-for-byte comparison, without a second full build.
add_executable(pdamp_local ${PROJECT_SOURCE_DIR}/app/main.cpp)
target_link_libraries(pdamp_local PRIVATE pdamp_cli pdamp_mpi pdamp_warnings)

# The plain build's pdamp (-DPDAMP_MPI=OFF), compared too when it is there: .ci/run builds it
# from the same sources in its first stage.
set(PDAMP_PLAIN_PDAMP "${PROJECT_SOURCE_DIR}/build/pdamp" CACHE FILEPATH "The non-MPI pdamp that same_answers.sh also compares")
add_test(NAME mpi.same_answers
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/same_answers.sh "${PDAMP_MPIRUN_LINE}" $<TARGET_FILE:pdamp_local>
                 $<TARGET_FILE:pdamp> ${PDAMP_PLAIN_PDAMP})
set_tests_properties(mpi.same_answers PROPERTIES LABELS mpi TIMEOUT 600)

# A worker killed with SIGKILL mid-study and mid-optimisation: the job ends in bounded time,
# the CSV and the checkpoint keep what finished, --resume gives the uninterrupted answer.
add_test(NAME mpi.rank_killed
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/rank_killed.sh "${PDAMP_MPIRUN_LINE}" $<TARGET_FILE:pdamp_local>
                 $<TARGET_FILE:pdamp>)
set_tests_properties(mpi.rank_killed PROPERTIES LABELS mpi TIMEOUT 600)
