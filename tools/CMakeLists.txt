add_executable(vdb_compare vdb_compare/main.cpp)
target_link_libraries(vdb_compare PRIVATE vdbc::cli nlohmann_json::nlohmann_json vdbc_warnings)
target_precompile_headers(vdb_compare REUSE_FROM vdbc)
if(VDBC_USE_MIMALLOC)
  # Debian's libmimalloc overrides malloc/free/new/delete: linked ahead of libstdc++ and libc
  # (the compiler adds them last), its definitions take their place for the whole process,
  # OpenVDB's leaves included. `vdb_compare --version` checks that it did.
  target_link_libraries(vdb_compare PRIVATE mimalloc)
  target_compile_definitions(vdb_compare PRIVATE VDBC_HAVE_MIMALLOC=1)
endif()

add_executable(vdbc_make_volumes make_volumes/main.cpp)
target_link_libraries(vdbc_make_volumes PRIVATE vdbc::vdbc vdbc_warnings)
target_precompile_headers(vdbc_make_volumes REUSE_FROM vdbc)

include(GNUInstallDirs)
install(TARGETS vdb_compare vdbc_make_volumes RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
