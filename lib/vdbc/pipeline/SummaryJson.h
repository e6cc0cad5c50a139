/// @file SummaryJson.h
/// @brief The typed pieces of summary.json (docs/summary.schema.json describes the whole):
/// numbers as numbers, lists as arrays, the camera and the algorithm specs as objects, the
/// gates with their counts and worst pixels.
#pragma once

#include "vdbc/compare/RunGates.h"
#include "vdbc/scene/Algorithm.h"
#include "vdbc/scene/Camera.h"

#include <nlohmann/json.hpp>

#include <string>
#include <utility>
#include <vector>

namespace vdbc {

using SummaryJson = nlohmann::ordered_json;

/// The version of summary.json's layout (its "schemaVersion"): raised when a field changes
/// meaning or type or goes away; new fields keep it.
constexpr int kSummarySchemaVersion = 1;

/// JSON numbers cannot be NaN or infinite: those become null.
SummaryJson jsonNumber(double v);

/// A setting's text as JSON: "true"/"false" -> boolean, a number -> number, a comma-separated
/// list of numbers -> array of numbers, anything else the string itself.
SummaryJson typedValue(const std::string& text);

/// The echoed options (key, text) as an object of typed values; the repeatable options
/// (volume, threshold, fail-metric, warn-metric) are arrays, as is any key given more than once;
/// "a" and "b" become spec objects (specJson).
SummaryJson optionsJson(const std::vector<std::pair<std::string, std::string>>& echo);

/// {"name", "canonical", "keys": {key: typed value}} of a resolved spec.
SummaryJson specJson(const AlgorithmSpec& spec);

/// {"projection", "width", "height", "eye", "forward", "right", "up", "halfWidth", "text"}
SummaryJson cameraJson(const Camera& camera);

/// {"result", "exitCode", "line", "gates": [...]} (docs/summary.schema.json, "gates").
SummaryJson gatesJson(const std::vector<RunGateResult>& results);

} // namespace vdbc
