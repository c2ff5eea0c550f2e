# report/: text, JSON and Markdown reports, VTK frames for ParaView, and the one gnuplot launcher.
file(GLOB PDAMP_REPORT_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(pdamp_report STATIC ${PDAMP_REPORT_SOURCES})
target_link_libraries(pdamp_report PUBLIC pdamp_optimize PRIVATE pdamp_warnings)
