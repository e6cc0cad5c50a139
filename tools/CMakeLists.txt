add_executable(vdb_compare
  vdb_compare/main.cpp
  vdb_compare/Options.cpp
  vdb_compare/Options.h)
target_link_libraries(vdb_compare PRIVATE vdbc::vdbc Boost::program_options nlohmann_json::nlohmann_json vdbc_warnings)
target_precompile_headers(vdb_compare REUSE_FROM vdbc)

add_executable(vdbc_make_volumes make_volumes/main.cpp)
target_link_libraries(vdbc_make_volumes PRIVATE vdbc::vdbc vdbc_warnings)
target_precompile_headers(vdbc_make_volumes REUSE_FROM vdbc)

include(GNUInstallDirs)
install(TARGETS vdb_compare vdbc_make_volumes RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
