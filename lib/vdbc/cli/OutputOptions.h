/// @file OutputOptions.h
/// @brief The command-line options of the outputs people open (issue 32): --exr-float,
/// --vdb-images, --colormap, --preview-range, --sheet, --height-field, --scatter, --no-plots.
#pragma once

#include "vdbc/pipeline/ResultFiles.h"

#include <boost/program_options.hpp>

#include <functional>
#include <string>

namespace vdbc {
namespace cli {

/// Add the options to @a desc.
void addOutputOptions(boost::program_options::options_description& desc);

/// Read them into @a out (options not given keep OutputSettings' defaults).
/// @throw vdbc::UsageError naming the option, the value and the choices.
void applyOutputOptions(const boost::program_options::variables_map& vm, OutputSettings& out);

/// @a put(key, value) for each setting of @a out that differs from the default (run.ini).
void echoOutputOptions(const OutputSettings& out,
                       const std::function<void(const std::string&, const std::string&)>& put);

/// The command line as one string for the EXR's "comments": "vdb_compare" and the arguments
/// (those with spaces or shell characters single-quoted), without the output folder (-o) and
/// the switches that leave every output as it is (--threads, --brick-mb, --no-skip,
/// --no-simd, --timings, -q), so that such runs still write byte-identical EXRs.
std::string commandLineText(int argc, const char* const* argv);

} // namespace cli
} // namespace vdbc
