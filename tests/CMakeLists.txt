# One GoogleTest binary with every Test*.cpp; gtest_discover_tests gives one CTest entry per test.
include(GoogleTest)
set(VDBC_TEST_SOURCES
  TestAlgorithms.cpp
  TestAnalyticScenes.cpp
  TestBench.cpp
  TestBlockOccupancy.cpp
  TestBrickMap.cpp
  TestCli.cpp
  TestColourThresholds.cpp
  TestConvergence.cpp
  TestExact.cpp
  TestExrIO.cpp
  TestOutputs.cpp
  TestOutputsCli.cpp
  TestOutputsReadBack.cpp
  TestGridDiff.cpp
  TestGates.cpp
  TestGating.cpp
  TestGridIO.cpp
  TestHostile.cpp
  TestOptions.cpp
  TestDenseToGrid.cpp
  TestPreview.cpp
  TestProbe.cpp
  TestProbeCli.cpp
  TestRayIntegrator.cpp
  TestReconstruction.cpp
  TestReport.cpp
  TestSampleVectors.cpp
  TestSequence.cpp
  TestScene.cpp
  TestSimd.cpp
  TestSkipping.cpp
  TestStability.cpp
  TestStepUnits.cpp
  TestTiles.cpp
  TestToyReconstruction.cpp
  TestVectorContinue.cpp
  TestVectorMetrics.cpp
  TestVolumeLoader.cpp
)
add_executable(vdbc_tests ${VDBC_TEST_SOURCES})
# TestGlyphs.cpp alone includes FreeType's headers (as lib/'s Figure.cpp): compiled on its own
add_library(vdbc_test_glyphs OBJECT TestGlyphs.cpp)
target_include_directories(vdbc_test_glyphs PRIVATE ${FREETYPE_INCLUDE_DIRS})
target_link_libraries(vdbc_test_glyphs PRIVATE vdbc::vdbc GTest::gtest vdbc_warnings)
target_sources(vdbc_tests PRIVATE $<TARGET_OBJECTS:vdbc_test_glyphs>)
target_link_libraries(vdbc_tests PRIVATE ${FREETYPE_LIBRARIES})
target_include_directories(vdbc_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(vdbc_tests PRIVATE vdbc::vdbc vdbc::cli GTest::gtest_main nlohmann_json::nlohmann_json ZLIB::ZLIB vdbc_warnings)
target_precompile_headers(vdbc_tests REUSE_FROM vdbc)
target_compile_definitions(vdbc_tests PRIVATE
  VDBC_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  VDBC_TOOL_PATH="$<TARGET_FILE:vdb_compare>"
  VDBC_MAKE_VOLUMES_PATH="$<TARGET_FILE:vdbc_make_volumes>")
if(VDBC_USE_MIMALLOC)
  target_compile_definitions(vdbc_tests PRIVATE VDBC_EXPECT_MIMALLOC=1) # the tool's allocator
endif()
add_dependencies(vdbc_tests vdb_compare vdbc_make_volumes)
gtest_discover_tests(vdbc_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)

# The folders of lib/vdbc/ include only from the folders before them (docs/DESIGN.md)
find_package(Python3 COMPONENTS Interpreter)
if(Python3_Interpreter_FOUND)
  add_test(NAME Layering.FoldersIncludeOnlyFromBelow
           COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/check_layers.py ${PROJECT_SOURCE_DIR})
endif()
# report.html in a real headless Chromium (skipped, exit 77, only when chromium is missing)
if(Python3_Interpreter_FOUND)
  add_test(NAME ReportPage.InChromium
           COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/browser/report_page_test.py
                   $<TARGET_FILE:vdb_compare> ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR})
  set_tests_properties(ReportPage.InChromium PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 300)
endif()
# summary.json and --json against docs/summary.schema.json, with python3 -m pytest and Debian's
# python3-jsonschema (tools/bootstrap.sh installs both)
if(Python3_Interpreter_FOUND)
  add_test(NAME python.summary_schema
           COMMAND ${Python3_EXECUTABLE} -m pytest -q -p no:cacheprovider
                   ${PROJECT_SOURCE_DIR}/tests/python/test_summary_schema.py)
  set_tests_properties(python.summary_schema PROPERTIES TIMEOUT 600
    ENVIRONMENT "VDBC_TOOL_PATH=$<TARGET_FILE:vdb_compare>;VDBC_SOURCE_DIR=${PROJECT_SOURCE_DIR}")
else()
  message(STATUS "python.summary_schema test skipped: no Python 3 interpreter")
endif()
# A real single-node Slurm cluster (slurm-wlm, munge): a sequence and a tile split submitted
# through tools/slurm/submit.sh, merged outputs against a local run (skipped, exit 77, with the
# reason when the daemons are missing or cannot start)
add_test(NAME Slurm.SequenceAndTilesOnACluster
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/slurm/slurm_cluster_test.sh
                 $<TARGET_FILE:vdb_compare> ${PROJECT_SOURCE_DIR})
set_tests_properties(Slurm.SequenceAndTilesOnACluster PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 900 RUN_SERIAL TRUE)
