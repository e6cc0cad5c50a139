# The vdbc library, one folder per stage; each folder includes only from the folders above it
# in this list (docs/DESIGN.md).

# core: errors, the image and volume types, inlining and SIMD helpers, atomic file replacement
set(VDBC_CORE_SOURCES
  vdbc/core/AtomicFile.cpp
  vdbc/core/AtomicFile.h
  vdbc/core/InputChecks.cpp
  vdbc/core/InputChecks.h
  vdbc/core/MemoryBudget.cpp
  vdbc/core/MemoryBudget.h
  vdbc/core/OutputSet.cpp
  vdbc/core/OutputSet.h
  vdbc/core/Exceptions.h
  vdbc/core/Image.cpp
  vdbc/core/Image.h
  vdbc/core/Inline.h
  vdbc/core/Process.cpp
  vdbc/core/Process.h
  vdbc/core/Simd.h
  vdbc/core/Volume.h
)
# scene: what is rendered: algorithm specs, camera, transfer function
set(VDBC_SCENE_SOURCES
  vdbc/scene/Algorithm.cpp
  vdbc/scene/Algorithm.h
  vdbc/scene/Camera.cpp
  vdbc/scene/Camera.h
  vdbc/scene/CameraMatrices.cpp
  vdbc/scene/CameraMatrices.h
  vdbc/scene/TransferFunction.cpp
  vdbc/scene/TransferFunction.h
)
# io: one file per format: volumes in (.vdb, raw, NRRD, MetaImage; the .vdb structure checks in
# io/vdb/), EXR, VDB grids and PNG out
set(VDBC_IO_SOURCES
  vdbc/io/ExrIO.cpp
  vdbc/io/ExrIO.h
  vdbc/io/Figure.h
  vdbc/io/GridIO.cpp
  vdbc/io/GridIO.h
  vdbc/io/LeafBufferWriter.h
  vdbc/io/Preview.cpp
  vdbc/io/Preview.h
  vdbc/io/DenseLoader.cpp
  vdbc/io/DenseToGrid.cpp
  vdbc/io/DenseToGrid.h
  vdbc/io/LoaderSupport.cpp
  vdbc/io/LoaderSupport.h
  vdbc/io/MetaImageLoader.cpp
  vdbc/io/NrrdLoader.cpp
  vdbc/io/RawLoader.cpp
  vdbc/io/VdbLoader.cpp
  vdbc/io/VolumeLoader.cpp
  vdbc/io/VolumeLoader.h
  vdbc/io/vdb/MappedBytes.h
  vdbc/io/vdb/VdbStructure.cpp
  vdbc/io/vdb/VdbStructure.h
)
# integrate: the one ray integrator: sampling, reconstruction, compositing
set(VDBC_INTEGRATE_SOURCES
  vdbc/integrate/AdaptiveSampling.h
  vdbc/integrate/Compositing.cpp
  vdbc/integrate/Compositing.h
  vdbc/integrate/ExactIntegrator.h
  vdbc/integrate/GaussKronrod.h
  vdbc/integrate/PreIntegrated.h
  vdbc/integrate/RayIntegrator.h
  vdbc/integrate/Reconstruction.h
  vdbc/integrate/Sampling.h
  vdbc/integrate/ThresholdSpec.cpp
  vdbc/integrate/ThresholdSpec.h
)
# access: fast voxel access for the ray loops: the dense/bricked voxel copy
set(VDBC_ACCESS_SOURCES
  vdbc/access/BrickMap.cpp
  vdbc/access/BrickMap.h
)
# skip: empty-space skipping: block occupancy and the spans of a ray through it
set(VDBC_SKIP_SOURCES
  vdbc/skip/BlockOccupancy.cpp
  vdbc/skip/BlockOccupancy.h
)
# render: tiles of rays through each side's integrator, the variant chosen once per render
set(VDBC_RENDER_SOURCES
  vdbc/render/Dispatch.cpp
  vdbc/render/DispatchExact.cpp
  vdbc/render/DispatchRayCast.cpp
  vdbc/render/DispatchSlices.cpp
  vdbc/render/IntegratorImpl.h
  vdbc/render/Render.cpp
  vdbc/render/MetricSelection.cpp
  vdbc/render/WorkLimits.cpp
  vdbc/render/WorkLimits.h
  vdbc/render/Render.h
)
# compare: image statistics, sample-vector metrics
set(VDBC_COMPARE_SOURCES
  vdbc/compare/Gates.cpp
  vdbc/compare/Gates.h
  vdbc/compare/Metrics.cpp
  vdbc/compare/Metrics.h
  vdbc/compare/RunGates.cpp
  vdbc/compare/RunGates.h
  vdbc/compare/SampleVectors.cpp
  vdbc/compare/SampleVectors.h
  vdbc/compare/VectorMetrics.cpp
  vdbc/compare/VectorMetrics.h
)
# diff: the voxel-level diff of two VDB files: per-grid results, mask and difference grids, gates
set(VDBC_DIFF_SOURCES
  vdbc/diff/DiffGate.cpp
  vdbc/diff/DiffGate.h
  vdbc/diff/DiffJob.cpp
  vdbc/diff/DiffJob.h
  vdbc/diff/GridDiff.cpp
  vdbc/diff/GridDiff.h
)
# report: what a person opens: the ray probe, report.html
set(VDBC_REPORT_SOURCES
  vdbc/report/Probe.cpp
  vdbc/report/Probe.h
  vdbc/report/Report.cpp
  vdbc/report/Report.h
)
# pipeline: the job: its stages from options to files, the summary
set(VDBC_PIPELINE_SOURCES
  vdbc/pipeline/Outputs.cpp
  vdbc/pipeline/Pipeline.cpp
  vdbc/pipeline/Pipeline.h
  vdbc/pipeline/ResultFiles.cpp
  vdbc/pipeline/ResultFiles.h
  vdbc/pipeline/ProbeRun.cpp
  vdbc/pipeline/ProbeRun.h
  vdbc/pipeline/Stages.cpp
  vdbc/pipeline/Stages.h
  vdbc/pipeline/Summary.cpp
  vdbc/pipeline/SummaryJson.cpp
  vdbc/pipeline/SummaryJson.h
  vdbc/pipeline/TileRun.cpp
  vdbc/pipeline/TileRun.h
)
# sequence: frame patterns and ranges, a run per frame, the sequence summary, progress
set(VDBC_SEQUENCE_SOURCES
  vdbc/sequence/FramePattern.cpp
  vdbc/sequence/FramePattern.h
  vdbc/sequence/Progress.cpp
  vdbc/sequence/Progress.h
  vdbc/sequence/Sequence.cpp
  vdbc/sequence/Sequence.h
)
# bench: the bench command: run time against error, analytic scenes
set(VDBC_BENCH_SOURCES
  vdbc/bench/AnalyticScenes.cpp
  vdbc/bench/AnalyticScenes.h
  vdbc/bench/Bench.cpp
  vdbc/bench/Bench.h
)

add_library(vdbc STATIC
  ${VDBC_CORE_SOURCES}
  ${VDBC_SCENE_SOURCES}
  ${VDBC_IO_SOURCES}
  ${VDBC_INTEGRATE_SOURCES}
  ${VDBC_ACCESS_SOURCES}
  ${VDBC_SKIP_SOURCES}
  ${VDBC_RENDER_SOURCES}
  ${VDBC_COMPARE_SOURCES}
  ${VDBC_DIFF_SOURCES}
  ${VDBC_REPORT_SOURCES}
  ${VDBC_PIPELINE_SOURCES}
  ${VDBC_SEQUENCE_SOURCES}
  ${VDBC_BENCH_SOURCES}
)
add_library(vdbc::vdbc ALIAS vdbc)
# Figure.cpp alone includes FreeType's headers: compiled on its own so that the include path
# of the other sources (and their ccache entries) does not depend on FreeType's
add_library(vdbc_figure OBJECT vdbc/io/Figure.cpp)
target_include_directories(vdbc_figure PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${FREETYPE_INCLUDE_DIRS})
target_link_libraries(vdbc_figure PRIVATE vdbc_warnings vdbc_sanitize)
target_sources(vdbc PRIVATE $<TARGET_OBJECTS:vdbc_figure>)
target_include_directories(vdbc PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_definitions(vdbc PUBLIC VDBC_VERSION="${PROJECT_VERSION}")
target_link_libraries(vdbc
  PUBLIC OpenVDB::openvdb TBB::tbb OpenEXR::OpenEXR Imath::Imath
  PRIVATE OpenEXR::OpenEXRCore PkgConfig::LIBDEFLATE PNG::PNG ${FREETYPE_LIBRARIES} ZLIB::ZLIB nlohmann_json::nlohmann_json
          vdbc_warnings vdbc_sanitize)
target_link_libraries(vdbc PUBLIC vdbc_sanitize)
# OpenVDB's headers cost 5-30 s per translation unit: parse them once.
target_precompile_headers(vdbc PRIVATE <openvdb/openvdb.h>)
if(VDBC_FUZZ)
  # In the fuzz build only fuzz_config links the whole library, and no option it parses
  # reaches the render dispatch: the dispatch's sources, most of a sanitizer build's time, are
  # built there unoptimised and without the sanitizers' and the fuzzer's instrumentation
  # (docs/FUZZING.md, "Build time")
  set_source_files_properties(vdbc/render/Dispatch.cpp vdbc/render/DispatchExact.cpp
    vdbc/render/DispatchRayCast.cpp vdbc/render/DispatchSlices.cpp
    PROPERTIES COMPILE_OPTIONS "-fno-sanitize=all;-O0;-g0" SKIP_PRECOMPILE_HEADERS ON)
endif()

# cli: the option layer of every subcommand, shared by the tool and the Python module
add_library(vdbc_cli STATIC vdbc/cli/GateOptions.cpp vdbc/cli/GateOptions.h vdbc/cli/Options.cpp
  vdbc/cli/Options.h vdbc/cli/OutputOptions.cpp vdbc/cli/OutputOptions.h
  vdbc/cli/SequenceOptions.cpp vdbc/cli/SequenceOptions.h)
add_library(vdbc::cli ALIAS vdbc_cli)
target_link_libraries(vdbc_cli PUBLIC vdbc::vdbc PRIVATE Boost::program_options vdbc_warnings)
target_precompile_headers(vdbc_cli REUSE_FROM vdbc)
