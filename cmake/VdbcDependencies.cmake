# Every external dependency of vdb_compare, found in one place. All are Debian packages; nothing
# is downloaded at build time.
list(APPEND CMAKE_MODULE_PATH /usr/lib/x86_64-linux-gnu/cmake/OpenVDB /usr/lib/cmake/OpenVDB)

find_package(Threads REQUIRED)
find_package(TBB CONFIG REQUIRED)
find_package(OpenVDB REQUIRED)                 # libopenvdb-dev -> OpenVDB::openvdb
find_package(Imath CONFIG REQUIRED)            # libimath-dev
find_package(OpenEXR 3 CONFIG REQUIRED)        # libopenexr-dev -> OpenEXR::OpenEXR
find_package(PNG REQUIRED)                     # libpng-dev: PNG previews
find_package(ZLIB REQUIRED)                    # zlib1g-dev: gzip-encoded NRRD / compressed MHD
find_package(nlohmann_json 3 CONFIG REQUIRED)  # nlohmann-json3-dev: summary.json
find_package(Boost 1.71 REQUIRED COMPONENTS program_options)

if(VDBC_BUILD_TESTS)
  find_package(GTest CONFIG REQUIRED)          # libgtest-dev
endif()
