# The Python module vdbcompare: python/vdbcompare/__init__.py and the native _vdbcompare, which
# runs the tool's own option layer (vdbc::cli) and vdbc::runJob. Built into
# ${CMAKE_BINARY_DIR}/python/vdbcompare: PYTHONPATH=build/python python3 -c "import vdbcompare".
pybind11_add_module(_vdbcompare MODULE _vdbcompare.cpp)
# The same static libraries as the tool's, position-independent (the top-level CMakeLists.txt);
# their symbols stay inside the module (only PyInit__vdbcompare is exported), so that a host
# that loads another copy of OpenVDB's or vdbc's code (Houdini, Nuke) binds to its own
target_link_libraries(_vdbcompare PRIVATE vdbc::cli vdbc::vdbc vdbc_warnings)
target_link_options(_vdbcompare PRIVATE -Wl,--exclude-libs,ALL)
set(VDBC_PYTHON_DIR ${CMAKE_BINARY_DIR}/python)
set_target_properties(_vdbcompare PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${VDBC_PYTHON_DIR}/vdbcompare)
add_custom_command(TARGET _vdbcompare POST_BUILD
  COMMAND ${CMAKE_COMMAND} -E copy_if_different ${CMAKE_CURRENT_SOURCE_DIR}/vdbcompare/__init__.py
          ${VDBC_PYTHON_DIR}/vdbcompare/__init__.py
  COMMENT "vdbcompare: python/vdbcompare/__init__.py into ${VDBC_PYTHON_DIR}")

if(VDBC_BUILD_TESTS AND VDBC_BUILD_TOOLS)
  # python3 -m pytest (Debian python3-pytest, python3-openimageio), from ctest: the module
  # against the tool
  add_test(NAME python.vdbcompare
           COMMAND ${Python3_EXECUTABLE} -m pytest -q -p no:cacheprovider
                   ${PROJECT_SOURCE_DIR}/tests/python/test_module.py)
  set_tests_properties(python.vdbcompare PROPERTIES TIMEOUT 600
    ENVIRONMENT "PYTHONPATH=${VDBC_PYTHON_DIR};VDBC_TOOL_PATH=$<TARGET_FILE:vdb_compare>;VDBC_SOURCE_DIR=${PROJECT_SOURCE_DIR}")
endif()
