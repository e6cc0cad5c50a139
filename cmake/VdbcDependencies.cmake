# Every external dependency of vdb_compare, found in one place. All are Debian packages; nothing
# is downloaded at build time.
list(APPEND CMAKE_MODULE_PATH /usr/lib/x86_64-linux-gnu/cmake/OpenVDB /usr/lib/cmake/OpenVDB)

find_package(Threads REQUIRED)
find_package(TBB CONFIG REQUIRED)
find_package(OpenVDB REQUIRED)                 # libopenvdb-dev -> OpenVDB::openvdb
find_package(Imath CONFIG REQUIRED)            # libimath-dev
find_package(OpenEXR 3 CONFIG REQUIRED)        # libopenexr-dev -> OpenEXR::OpenEXR
find_package(PNG REQUIRED)                     # libpng-dev: PNG previews
find_package(Freetype REQUIRED)                # libfreetype-dev: text in figures (font: fonts-dejavu-core)
find_package(ZLIB REQUIRED)                    # zlib1g-dev: gzip-encoded NRRD / compressed MHD
find_package(nlohmann_json 3 CONFIG REQUIRED)  # nlohmann-json3-dev: summary.json
find_package(Boost 1.71 REQUIRED COMPONENTS program_options)
# libdeflate-dev: the zlib streams of the float planes report.html embeds (docs/DESIGN.md,
# "Dependencies"). 1.14 ships a pkg-config file, no CMake package.
find_package(PkgConfig REQUIRED)
pkg_check_modules(LIBDEFLATE REQUIRED IMPORTED_TARGET GLOBAL libdeflate)

# libmimalloc-dev: the vdb_compare tool's allocator (README, "Memory allocator"). Optional: the
# tool falls back to glibc's malloc, tuned in its main. The library never links it: an
# allocator is the application's choice.
set(VDBC_ALLOCATOR "auto" CACHE STRING "Allocator of the vdb_compare tool: auto, mimalloc or system")
set_property(CACHE VDBC_ALLOCATOR PROPERTY STRINGS auto mimalloc system)
if(NOT VDBC_ALLOCATOR MATCHES "^(auto|mimalloc|system)$")
  message(FATAL_ERROR "VDBC_ALLOCATOR is '${VDBC_ALLOCATOR}'; valid: auto, mimalloc, system")
endif()
set(VDBC_USE_MIMALLOC OFF)
if(VDBC_SANITIZE AND VDBC_ALLOCATOR STREQUAL "mimalloc")
  message(FATAL_ERROR "VDBC_ALLOCATOR=mimalloc with VDBC_SANITIZE: AddressSanitizer needs its own malloc; use auto or system")
endif()
if(VDBC_SANITIZE)
  message(STATUS "vdb_compare allocator: the sanitizers' malloc (VDBC_SANITIZE)")
elseif(NOT VDBC_ALLOCATOR STREQUAL "system")
  if(VDBC_ALLOCATOR STREQUAL "mimalloc")
    find_package(mimalloc 2 CONFIG REQUIRED)
  else()
    find_package(mimalloc 2 CONFIG QUIET)
  endif()
  if(TARGET mimalloc)
    set(VDBC_USE_MIMALLOC ON)
    message(STATUS "vdb_compare allocator: mimalloc ${mimalloc_VERSION}")
  else()
    message(STATUS "vdb_compare allocator: glibc malloc (libmimalloc-dev not found)")
  endif()
endif()

if(VDBC_BUILD_TESTS)
  find_package(GTest CONFIG REQUIRED)          # libgtest-dev
endif()
