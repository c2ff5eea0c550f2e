find_package(GTest REQUIRED)
include(GoogleTest)
file(GLOB PDAMP_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
add_executable(pdamp_tests ${PDAMP_TEST_SOURCES})
target_link_libraries(pdamp_tests PRIVATE pdamp_opt GTest::gtest_main pdamp_warnings)
target_compile_definitions(pdamp_tests PRIVATE PDAMP_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                                               PDAMP_BINARY="$<TARGET_FILE:pdamp>")
add_dependencies(pdamp_tests pdamp)
# PRE_TEST: the test list is read when ctest runs, not after the link, so a sanitizer build's
# binary first runs under the environment of its test preset (and .ci/run's setarch for TSan).
gtest_discover_tests(pdamp_tests DISCOVERY_TIMEOUT 60 DISCOVERY_MODE PRE_TEST PROPERTIES TIMEOUT 600)
add_subdirectory(fuzz)
