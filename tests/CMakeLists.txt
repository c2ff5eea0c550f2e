find_package(GTest REQUIRED)
include(GoogleTest)
# Tests mirror the libraries' folders (sim/, exec/, optimize/, bench/, app/) and are selected by
# CTest label: "unit" (fast checks of one module), "validation" (physics against closed forms and
# references), "slow" (long runs: every test of a suite whose name ends in Slow or SlowThreads),
# "fuzz" (the fuzz targets' corpus replays). A test that runs simulations on several threads (a
# suite whose name ends in Threads) is labelled LABEL-threads, which -L and -LE read as regular
# expressions: `ctest -L unit` includes unit-threads, `ctest -LE slow` leaves slow-threads out, and
# `ctest -L threads` (the TSan stage) runs just these.
#
# A sanitizer stage that runs only some tests builds only their files (the TSan preset: the
# files holding the threads tests); empty, the default: every file.
set(PDAMP_TEST_FILES "" CACHE STRING "Test files to build (semicolon list of paths under tests/; empty: all)")
option(PDAMP_FUZZ_REPLAY "Build the fuzz targets' corpus replays as tests" ON)

# One GoogleTest executable of `files` (paths under tests/), its tests labelled `label`.
function(pdamp_add_tests name label)
  set(files ${ARGN})
  if(PDAMP_TEST_FILES)
    set(kept "")
    foreach(f ${files})
      if(f IN_LIST PDAMP_TEST_FILES)
        list(APPEND kept ${f})
      endif()
    endforeach()
    set(files ${kept})
  endif()
  if(NOT files)
    return()
  endif()
  list(TRANSFORM files PREPEND ${CMAKE_CURRENT_SOURCE_DIR}/)
  add_executable(${name} ${files})
  target_link_libraries(${name} PRIVATE pdamp_cli GTest::gtest_main pdamp_warnings)
  target_compile_definitions(${name} PRIVATE PDAMP_SOURCE_DIR="${PROJECT_SOURCE_DIR}" PDAMP_BINARY="$<TARGET_FILE:pdamp>")
  add_dependencies(${name} pdamp)
  # PRE_TEST: the test list is read when ctest runs, not after the link, so a sanitizer build's
  # binary first runs under the environment of its test preset.
  set(common DISCOVERY_TIMEOUT 60 DISCOVERY_MODE PRE_TEST)
  gtest_discover_tests(${name} TEST_FILTER "-*Slow.*:*Threads.*" ${common} PROPERTIES TIMEOUT 600 LABELS ${label})
  gtest_discover_tests(${name} TEST_FILTER "*Threads.*-*Slow*" ${common} PROPERTIES TIMEOUT 600
                       LABELS ${label}-threads)
  gtest_discover_tests(${name} TEST_FILTER "*Slow.*" ${common} PROPERTIES TIMEOUT 600 LABELS slow)
  gtest_discover_tests(${name} TEST_FILTER "*SlowThreads.*" ${common} PROPERTIES TIMEOUT 600
                       LABELS slow-threads)
endfunction()

pdamp_add_tests(pdamp_sim_unit_tests unit sim/design_test.cpp sim/determinism_test.cpp sim/skips_test.cpp
                sim/states_test.cpp)
pdamp_add_tests(pdamp_sim_validation_tests validation sim/contact_test.cpp sim/event_driven_test.cpp
                sim/free_flight_test.cpp sim/ledger_test.cpp sim/rest_steps_test.cpp sim/special_cases_test.cpp
                sim/structure_test.cpp)
pdamp_add_tests(pdamp_exec_unit_tests unit exec/checkpoint_test.cpp exec/output_test.cpp)
pdamp_add_tests(pdamp_optimize_unit_tests unit optimize/optimize_test.cpp optimize/peak_fit_test.cpp
                optimize/study_test.cpp)
pdamp_add_tests(pdamp_optimize_validation_tests validation optimize/trust_test.cpp
                optimize/vertex_placement_test.cpp)
pdamp_add_tests(pdamp_bench_unit_tests unit bench/bench_reference_test.cpp bench/restitution_test.cpp bench/soak_test.cpp
                bench/stress_test.cpp)
pdamp_add_tests(pdamp_app_unit_tests unit app/cli_test.cpp app/design_files_test.cpp app/reliability_test.cpp)

# cmake --install into a temporary prefix, then the installed pdamp from another folder.
if(NOT PDAMP_TEST_FILES)
  add_test(NAME Install.TheInstalledBinaryFindsItsDataFromAnotherFolder
           COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/app/install_test.sh ${PROJECT_BINARY_DIR})
  set_tests_properties(Install.TheInstalledBinaryFindsItsDataFromAnotherFolder PROPERTIES LABELS unit TIMEOUT 300)

  # The completion script and man page made from the help (CMakeLists.txt, scripts/man-page.sh).
  if(NOT PDAMP_MPI)
    add_test(NAME Help.CompletionAndManPageFollowTheHelp COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/app/help_test.sh
                                                                 ${PROJECT_BINARY_DIR})
    set_tests_properties(Help.CompletionAndManPageFollowTheHelp PROPERTIES LABELS unit TIMEOUT 60)
  endif()

  # Tests in Python need a python3 with their modules (Debian's python3-vtk9, python3-jsonschema);
  # the first python3 on PATH may be another one (pyenv), so /usr/bin/python3 is tried too.
  # pdamp_python_with(VAR "import ...") caches in VAR the first that runs the import.
  function(pdamp_python_with var import)
    if(${var})
      return()
    endif()
    find_program(pdamp_python3 python3)
    foreach(candidate ${pdamp_python3} /usr/bin/python3)
      execute_process(COMMAND ${candidate} -c "${import}" RESULT_VARIABLE rc OUTPUT_QUIET ERROR_QUIET)
      if(rc EQUAL 0)
        set(${var} ${candidate} CACHE FILEPATH "python3 that runs '${import}', for a test" FORCE)
        return()
      endif()
    endforeach()
  endfunction()

  # simulate --vtk read back with VTK's own reader, as ParaView reads it.
  pdamp_python_with(PDAMP_VTK_PYTHON "import vtk, numpy")
  if(PDAMP_VTK_PYTHON)
    add_test(NAME Vtk.SimulateFramesReadBackWithVtk
             COMMAND ${PDAMP_VTK_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/app/vtk_test.py $<TARGET_FILE:pdamp>
                     ${PROJECT_SOURCE_DIR})
    set_tests_properties(Vtk.SimulateFramesReadBackWithVtk PROPERTIES LABELS unit TIMEOUT 120)
  else()
    message(STATUS "No python3 with the vtk module (python3-vtk9): the --vtk read-back test is not registered")
  endif()

  # docs/design.schema.json against its page, the shipped designs and pdamp's reader.
  pdamp_python_with(PDAMP_JSONSCHEMA_PYTHON "import jsonschema; jsonschema.Draft202012Validator")
  if(PDAMP_JSONSCHEMA_PYTHON)
    add_test(NAME Schema.TheDesignSchemaAgreesWithThePageAndTheReader
             COMMAND ${PDAMP_JSONSCHEMA_PYTHON} -B ${CMAKE_CURRENT_SOURCE_DIR}/app/schema_test.py $<TARGET_FILE:pdamp>
                     ${PROJECT_SOURCE_DIR})
    set_tests_properties(Schema.TheDesignSchemaAgreesWithThePageAndTheReader PROPERTIES LABELS unit TIMEOUT 120)
  else()
    message(STATUS "No python3 with jsonschema (python3-jsonschema): the design-schema test is not registered")
  endif()
endif()

# The Python module (python/) from the python3 it was built for, beside the command line it must
# agree with.
if(PDAMP_PYTHON AND NOT PDAMP_TEST_FILES)
  add_test(NAME Python.TheModuleDrivesTheLibrariesAsTheCliDoes COMMAND ${Python3_EXECUTABLE} -B ${CMAKE_CURRENT_SOURCE_DIR}/python/test_module.py)
  set_tests_properties(Python.TheModuleDrivesTheLibrariesAsTheCliDoes PROPERTIES LABELS unit TIMEOUT 300
                       ENVIRONMENT "PYTHONPATH=$<TARGET_FILE_DIR:pdamp_python>;PDAMP_BINARY=$<TARGET_FILE:pdamp>")
endif()

if(PDAMP_FUZZ_REPLAY)
  add_subdirectory(fuzz)
endif()
