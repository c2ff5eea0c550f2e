find_package(GTest REQUIRED)
include(GoogleTest)
# A sanitizer stage that runs only some tests builds only their files (the TSan preset: the
# threaded tests); empty, the default: every *_test.cpp.
set(PDAMP_TEST_FILES "" CACHE STRING "Test files to build (semicolon list of names in tests/; empty: all)")
option(PDAMP_FUZZ_REPLAY "Build the fuzz targets' corpus replays as tests" ON)
if(PDAMP_TEST_FILES)
  list(TRANSFORM PDAMP_TEST_FILES PREPEND ${CMAKE_CURRENT_SOURCE_DIR}/ OUTPUT_VARIABLE PDAMP_TEST_SOURCES)
else()
  file(GLOB PDAMP_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
endif()
add_executable(pdamp_tests ${PDAMP_TEST_SOURCES})
target_link_libraries(pdamp_tests PRIVATE pdamp_cli GTest::gtest_main pdamp_warnings)
target_compile_definitions(pdamp_tests PRIVATE PDAMP_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                                               PDAMP_BINARY="$<TARGET_FILE:pdamp>")
add_dependencies(pdamp_tests pdamp)
# PRE_TEST: the test list is read when ctest runs, not after the link, so a sanitizer build's
# binary first runs under the environment of its test preset.
gtest_discover_tests(pdamp_tests DISCOVERY_TIMEOUT 60 DISCOVERY_MODE PRE_TEST PROPERTIES TIMEOUT 600)
if(PDAMP_FUZZ_REPLAY)
  add_subdirectory(fuzz)
endif()
