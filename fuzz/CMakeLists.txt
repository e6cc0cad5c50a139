# libFuzzer targets (VDBC_FUZZ=ON, clang only). Every project object is built with
# -fsanitize=fuzzer-no-link,address,undefined (cmake/VdbcWarnings.cmake); these link libFuzzer's
# main and the library (fuzz_config the option layer too), compiled once for all of them. Run
# them with fuzz/run_fuzzers.sh (docs/FUZZING.md).
set(VDBC_FUZZ_TARGETS fuzz_nrrd fuzz_mhd fuzz_raw fuzz_tf fuzz_specs fuzz_config fuzz_vdb)
foreach(t ${VDBC_FUZZ_TARGETS})
  if(t MATCHES "^fuzz_(nrrd|mhd|vdb)$")
    add_executable(${t} fuzz_file.cpp FuzzSupport.h)
  else()
    add_executable(${t} ${t}.cpp FuzzSupport.h)
  endif()
  target_link_options(${t} PRIVATE -fsanitize=fuzzer)
  target_link_libraries(${t} PRIVATE vdbc::vdbc vdbc_warnings)
endforeach()
target_link_libraries(fuzz_config PRIVATE vdbc::cli)
target_compile_definitions(fuzz_nrrd PRIVATE FUZZ_FILE_NAME="in.nrrd")
target_compile_definitions(fuzz_mhd PRIVATE FUZZ_FILE_NAME="in.mha")
target_compile_definitions(fuzz_vdb PRIVATE FUZZ_FILE_NAME="in.vdb" FUZZ_ALSO_FOG=1)
add_custom_target(fuzzers DEPENDS ${VDBC_FUZZ_TARGETS})
