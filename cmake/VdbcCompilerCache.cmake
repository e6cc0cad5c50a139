# Use ccache as the compiler launcher when it is installed. The sloppiness settings let ccache
# cache translation units that use the precompiled OpenVDB header; CCACHE_BASEDIR makes the
# paths of this checkout relative, so that two clones in different folders share the cache.
find_program(VDBC_CCACHE ccache)
if(VDBC_CCACHE AND NOT CMAKE_CXX_COMPILER_LAUNCHER)
  set(CMAKE_CXX_COMPILER_LAUNCHER
      ${CMAKE_COMMAND} -E env CCACHE_SLOPPINESS=pch_defines,time_macros,include_file_mtime,include_file_ctime
      CCACHE_BASEDIR=${CMAKE_SOURCE_DIR} CCACHE_NOHASHDIR=1
      ${VDBC_CCACHE})
  message(STATUS "vdb_compare: using ccache (${VDBC_CCACHE})")
endif()
