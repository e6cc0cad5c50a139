# libFuzzer targets (VDBC_FUZZ=ON, clang only): every project target is built with
# -fsanitize=fuzzer-no-link,address,undefined (cmake/VdbcWarnings.cmake), these link libFuzzer's
# main. Run them with fuzz/run_fuzzers.sh (docs/FUZZING.md).
set(VDBC_FUZZ_TARGETS fuzz_nrrd fuzz_mhd fuzz_raw fuzz_tf fuzz_specs fuzz_config fuzz_vdb)
foreach(t ${VDBC_FUZZ_TARGETS})
  add_executable(${t} ${t}.cpp FuzzSupport.h)
  target_link_libraries(${t} PRIVATE vdbc::vdbc vdbc_warnings)
  target_link_options(${t} PRIVATE -fsanitize=fuzzer)
endforeach()
# The config reader lives in the option layer
target_link_libraries(fuzz_config PRIVATE vdbc::cli)
add_custom_target(fuzzers DEPENDS ${VDBC_FUZZ_TARGETS})
