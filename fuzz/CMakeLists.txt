# libFuzzer targets (VDBC_FUZZ=ON, clang only). Every project object is built with
# -fsanitize=fuzzer-no-link,address,undefined (cmake/VdbcWarnings.cmake); these link libFuzzer's
# main. All but fuzz_config link only the sources of the parsers they exercise
# (vdbc_fuzz_parsers), not the whole library: the render dispatch is the slowest part of a
# sanitizer build and no parser reaches it. Run them with fuzz/run_fuzzers.sh (docs/FUZZING.md).
set(p ${PROJECT_SOURCE_DIR}/lib/vdbc)
# The text parsers (algorithm specs, metric groups, vector metrics): fuzz_specs links these only
add_library(vdbc_fuzz_text STATIC
  ${p}/scene/Algorithm.cpp ${p}/compare/VectorMetrics.cpp ${p}/compare/SampleVectors.cpp
  ${p}/render/MetricSelection.cpp)
target_include_directories(vdbc_fuzz_text PUBLIC ${PROJECT_SOURCE_DIR}/lib)
target_compile_definitions(vdbc_fuzz_text PUBLIC VDBC_VERSION="${PROJECT_VERSION}")
target_link_libraries(vdbc_fuzz_text
  PUBLIC OpenVDB::openvdb TBB::tbb Imath::Imath vdbc_sanitize
  PRIVATE vdbc_warnings)
# The file loaders and the transfer-function parser
add_library(vdbc_fuzz_parsers STATIC
  ${p}/core/AtomicFile.cpp ${p}/core/InputChecks.cpp ${p}/core/MemoryBudget.cpp
  ${p}/core/OutputSet.cpp ${p}/core/Process.cpp
  ${p}/scene/Camera.cpp ${p}/scene/TransferFunction.cpp
  ${p}/io/VolumeLoader.cpp ${p}/io/LoaderSupport.cpp ${p}/io/DenseLoader.cpp ${p}/io/DenseToGrid.cpp ${p}/io/NrrdLoader.cpp
  ${p}/io/MetaImageLoader.cpp ${p}/io/RawLoader.cpp ${p}/io/VdbLoader.cpp
  ${p}/io/vdb/VdbStructure.cpp)
target_link_libraries(vdbc_fuzz_parsers
  PUBLIC vdbc_fuzz_text OpenVDB::openvdb TBB::tbb Imath::Imath ZLIB::ZLIB Boost::program_options
         nlohmann_json::nlohmann_json vdbc_sanitize
  PRIVATE vdbc_warnings)
target_precompile_headers(vdbc_fuzz_parsers PRIVATE <openvdb/openvdb.h>)

set(VDBC_FUZZ_TARGETS fuzz_nrrd fuzz_mhd fuzz_raw fuzz_tf fuzz_specs fuzz_config fuzz_vdb)
foreach(t ${VDBC_FUZZ_TARGETS})
  if(t MATCHES "^fuzz_(nrrd|mhd|vdb)$")
    add_executable(${t} fuzz_file.cpp FuzzSupport.h)
  else()
    add_executable(${t} ${t}.cpp FuzzSupport.h)
  endif()
  target_link_options(${t} PRIVATE -fsanitize=fuzzer)
  if(t STREQUAL "fuzz_config")
    # The option layer's BenchJob defaults reach the bench, its job the render dispatch: the
    # whole library
    target_link_libraries(${t} PRIVATE vdbc::cli vdbc_warnings)
  elseif(t STREQUAL "fuzz_specs")
    target_link_libraries(${t} PRIVATE vdbc_fuzz_text vdbc_warnings)
  else()
    target_link_libraries(${t} PRIVATE vdbc_fuzz_parsers vdbc_warnings)
  endif()
endforeach()
target_compile_definitions(fuzz_nrrd PRIVATE FUZZ_FILE_NAME="in.nrrd")
target_compile_definitions(fuzz_mhd PRIVATE FUZZ_FILE_NAME="in.mha")
target_compile_definitions(fuzz_vdb PRIVATE FUZZ_FILE_NAME="in.vdb" FUZZ_ALSO_FOG=1)
add_custom_target(fuzzers DEPENDS ${VDBC_FUZZ_TARGETS})
