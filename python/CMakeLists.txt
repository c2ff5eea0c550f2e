# python/: the Python module `pdamp` (pybind11), a thin driver like the command line: it loads
# designs with the CLI's reader and --set overrides, calls the libraries' simulate, sweep,
# optimize and study, and returns the CLI's JSON answers as Python objects (series as numpy
# arrays). It holds no physics.
pybind11_add_module(pdamp_python MODULE NO_EXTRAS module.cpp)
set_target_properties(pdamp_python PROPERTIES OUTPUT_NAME pdamp LIBRARY_OUTPUT_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
target_link_libraries(pdamp_python PRIVATE pdamp_cli pdamp_warnings)

# Debian's python3 reads /usr/lib/python3/dist-packages (the package's prefix /usr); another
# prefix is named with -DPDAMP_PYTHON_INSTALL_DIR.
set(PDAMP_PYTHON_INSTALL_DIR "lib/python3/dist-packages" CACHE STRING "Where `cmake --install` puts the Python module, under the prefix")
install(TARGETS pdamp_python LIBRARY DESTINATION ${PDAMP_PYTHON_INSTALL_DIR})
