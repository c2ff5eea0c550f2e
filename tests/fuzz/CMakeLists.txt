# Fuzz targets. With PDAMP_FUZZ (clang): libFuzzer executables fuzz_<target>. In the
# normal build: fuzz_replay_<target>, the same entry point under a plain main() that reads the
# seed corpus corpus/<target>/, registered as the CTest test FuzzReplay.<target>.
set(PDAMP_FUZZ_TARGETS design set simulate journal)
#
# The targets need only the CLI's loading, limits and output checks (app/cli_common.cpp,
# exec/limits.cpp, exec/output.cpp), so they build those three files themselves, and the journal
# target the checkpoint's reader (exec/runner.cpp): a fuzz build compiles no more than it fuzzes.
# The replays link them from pdamp_cli and the libraries below it, which the normal build has
# compiled anyway.
if(PDAMP_FUZZ)
  add_library(pdamp_fuzz_common STATIC fuzz_common.cpp ${PROJECT_SOURCE_DIR}/app/cli_common.cpp
                                       ${PROJECT_SOURCE_DIR}/exec/limits.cpp ${PROJECT_SOURCE_DIR}/exec/output.cpp)
  target_link_libraries(pdamp_fuzz_common PUBLIC pdamp_sim CLI11::CLI11 PRIVATE pdamp_warnings)
  # pdamp_exec's definition, which the CLI's files and the journal read.
  target_compile_definitions(pdamp_fuzz_common PUBLIC PDAMP_VERSION="${PROJECT_VERSION}")
else()
  add_library(pdamp_fuzz_common STATIC fuzz_common.cpp)
  target_link_libraries(pdamp_fuzz_common PUBLIC pdamp_cli PRIVATE pdamp_warnings)
endif()
target_include_directories(pdamp_fuzz_common PUBLIC ${PROJECT_SOURCE_DIR})
target_compile_definitions(pdamp_fuzz_common PUBLIC PDAMP_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
foreach(t ${PDAMP_FUZZ_TARGETS})
  if(PDAMP_FUZZ)
    add_executable(fuzz_${t} fuzz_${t}.cpp)
    target_link_options(fuzz_${t} PRIVATE -fsanitize=fuzzer)
    target_link_libraries(fuzz_${t} PRIVATE pdamp_fuzz_common pdamp_warnings)
    if(t STREQUAL "journal")
      target_sources(fuzz_journal PRIVATE ${PROJECT_SOURCE_DIR}/exec/runner.cpp)
    endif()
  else()
    add_executable(fuzz_replay_${t} fuzz_${t}.cpp replay_main.cpp)
    target_link_libraries(fuzz_replay_${t} PRIVATE pdamp_fuzz_common pdamp_warnings)
    add_test(NAME FuzzReplay.${t} COMMAND fuzz_replay_${t} ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${t})
    set_tests_properties(FuzzReplay.${t} PROPERTIES TIMEOUT 600 LABELS fuzz)
  endif()
endforeach()
