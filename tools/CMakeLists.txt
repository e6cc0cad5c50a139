# The option layer of every subcommand, shared by the tool and the Python module (which runs
# the same parser on the keyword options it is given)
add_library(vdbc_options STATIC
  vdb_compare/GateOptions.cpp
  vdb_compare/GateOptions.h
  vdb_compare/Options.cpp
  vdb_compare/Options.h)
target_include_directories(vdbc_options PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/vdb_compare)
target_link_libraries(vdbc_options PUBLIC vdbc::vdbc PRIVATE Boost::program_options vdbc_warnings)
target_precompile_headers(vdbc_options REUSE_FROM vdbc)

add_executable(vdb_compare vdb_compare/main.cpp)
target_link_libraries(vdb_compare PRIVATE vdbc_options vdbc::vdbc nlohmann_json::nlohmann_json vdbc_warnings)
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
