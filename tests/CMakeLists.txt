# One GoogleTest binary with every Test*.cpp; gtest_discover_tests gives one CTest entry per test.
include(GoogleTest)
set(VDBC_TEST_SOURCES
  TestAlgorithms.cpp
  TestAnalyticScenes.cpp
  TestBench.cpp
  TestBlockOccupancy.cpp
  TestBrickMap.cpp
  TestCli.cpp
  TestConvergence.cpp
  TestExrIO.cpp
  TestGridIO.cpp
  TestOptions.cpp
  TestPreview.cpp
  TestRayIntegrator.cpp
  TestReconstruction.cpp
  TestSampleVectors.cpp
  TestScene.cpp
  TestSimd.cpp
  TestSkipping.cpp
  TestStability.cpp
  TestToyReconstruction.cpp
  TestVectorMetrics.cpp
  TestVolumeLoader.cpp
)
add_executable(vdbc_tests ${VDBC_TEST_SOURCES})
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
