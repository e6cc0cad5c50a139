/// @file GateOptions.h
/// @brief The gate options of compare (idiff's image thresholds, --fail-metric, --warn-metric)
/// as one block of Boost.Program_options, added to the option layer by Options.cpp.
#pragma once

#include "vdbc/compare/Gates.h"

#include <boost/program_options.hpp>

#include <functional>
#include <string>
#include <vector>

namespace vdbc {
namespace cli {

/// The options, with their help (README "Gates, exit codes").
boost::program_options::options_description gateOptions();

/// The gates the options ask for: the image failure and warning gates when any image option
/// is given (--fail-above T is --fail T, and --warn T unless --warn is given), then every
/// --fail-metric and --warn-metric in order. @a put receives each effective setting (key,
/// text) for run.ini and the summary.
/// @throw vdbc::UsageError for a bad value (the metric names are checked by the job)
std::vector<vdbc::Gate> gatesFromOptions(
    const boost::program_options::variables_map& vm,
    const std::function<void(const std::string&, const std::string&)>& put);

} // namespace cli
} // namespace vdbc
