# Benchmark harness of issue 5 (speed targets): small helper programs used by
# bench/run_benchmarks.sh. Built only with -DVDBC_BUILD_BENCH=ON (top-level CMakeLists.txt).
#
#   raw_to_vdb   any volume vdb_compare reads (raw, NRRD, MHD, .vdb) -> a .vdb of one float grid,
#                optionally normalised to 0..1, for vdb_render; prints the grid's memUsage;
#                --dense: the domain as a dense f32 raw array, for VTK (bench/vtk_real.py)
#   dense_loop   the limit: a hand-written dense-array ray caster (same rays, samples,
#                reconstruction, transfer function and compositing as vdb_compare's regular
#                algorithm, no metrics, no skipping), checked against vdb_compare's render.exr
#   output_writers times the compare.exr and metrics.vdb writers on one run's outputs
#   dense_to_grid the dense loaders' conversion: copyDenseToGrid's leaves against copyFromDense
#   diff_bench   the grid diff against a per-voxel accessor loop (issue 34's speed targets)
#   diff_fingerprint every field of the grid diff's results on 72 cases, to compare two builds bit for bit
#   make_blobs   deterministic sparse scene of Gaussian blobs in a 1024^3 box (skipping target),
#                and --dense: a dense 256^3 u8 raw volume where every voxel is non-zero
#   make_sequence two sequences A, B of moving Gaussian blobs in a 1024^3 box (bench/sequence_bench.sh)
#   vdbc_kernels Google Benchmark: ns per sample for each sampling x reconstruction x value mode
#   vdbc_backends Google Benchmark: trilinear samples from OpenVDB's BoxSampler, vdb_compare's tree
#                and copy paths and NanoVDB (the sampling backend question of issue 5); built when
#                NanoVDB's headers are found (Debian libnanovdb-dev, header-only)
#
# Same compiler flags as vdb_compare (the build type's), so the comparisons are like for like.
foreach(tool raw_to_vdb dense_loop make_blobs make_sequence output_writers dense_to_grid diff_bench diff_fingerprint)
  add_executable(${tool} ${tool}.cpp)
  target_link_libraries(${tool} PRIVATE vdbc::vdbc vdbc_warnings)
  target_precompile_headers(${tool} REUSE_FROM vdbc)
endforeach()

# The per-sample kernels (Google Benchmark, Debian libbenchmark-dev)
find_package(benchmark REQUIRED)
add_executable(vdbc_kernels kernels.cpp)
target_link_libraries(vdbc_kernels PRIVATE vdbc::vdbc vdbc_warnings benchmark::benchmark)
target_precompile_headers(vdbc_kernels REUSE_FROM vdbc)

# NanoVDB against the tree and copy paths (header-only: nothing to link)
find_path(NANOVDB_INCLUDE_DIR nanovdb/NanoVDB.h)
if(NANOVDB_INCLUDE_DIR)
  add_executable(vdbc_backends backends.cpp)
  target_include_directories(vdbc_backends PRIVATE ${NANOVDB_INCLUDE_DIR})
  target_link_libraries(vdbc_backends PRIVATE vdbc::vdbc vdbc_warnings benchmark::benchmark)
  target_precompile_headers(vdbc_backends REUSE_FROM vdbc)
else()
  message(STATUS "NanoVDB headers not found (libnanovdb-dev): vdbc_backends not built")
endif()
