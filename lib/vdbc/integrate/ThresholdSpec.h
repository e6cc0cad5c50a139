/// @file ThresholdSpec.h
/// @brief The text form of a threshold tau: `[QUANTITY:]VALUE` (docs/METRICS.md, "Thresholds").
///
/// QUANTITY is what the accumulated ray is compared with (ThresholdQuantity): `opacity` (the
/// default when no quantity is written), `lum` (Rec. 709 luminance of the premultiplied
/// accumulated colour), `red`, `green` or `blue`; VALUE a number in [0, 1]. Examples: `0.11`,
/// `opacity:0.5`, `lum:0.3`, `red:0.2`.
#pragma once

#include "vdbc/integrate/Compositing.h"

#include <string>
#include <vector>

namespace vdbc {

/// The spelling of a quantity in threshold specs ("opacity", "lum", "red", "green", "blue").
const char* thresholdQuantityName(ThresholdQuantity q);

struct ThresholdSpec
{
    ThresholdQuantity quantity = ThresholdQuantity::Opacity;
    double value = 0.0;
};

/// Parse one threshold. Blanks around the fields are ignored; the quantity is case-sensitive.
/// @throw UsageError naming @a text and listing the quantities for an unknown quantity, and
///        for a value that is not a number in [0, 1].
ThresholdSpec parseThresholdSpec(const std::string& text);

/// The text that parses back to the threshold: the value alone for an opacity,
/// `QUANTITY:VALUE` otherwise, the value in shortest round-trip form (`lum:0.3`).
std::string thresholdSpecText(ThresholdQuantity quantity, double value);

/// The threshold specs of @a s, one per threshold (thresholdSpecText()).
std::vector<std::string> thresholdSpecTexts(const IntegratorSettings& s);

/// True when some threshold of @a s is not an opacity.
bool hasColourThresholds(const IntegratorSettings& s);

} // namespace vdbc
