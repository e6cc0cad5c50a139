#include "vdbc/integrate/ThresholdSpec.h"

#include "vdbc/core/Exceptions.h"
#include "vdbc/core/Text.h"

#include <cmath>
#include <cstdio>
#include <cstdlib>

namespace vdbc {

namespace {

const ThresholdQuantity kQuantities[] = {ThresholdQuantity::Opacity, ThresholdQuantity::Luminance,
                                         ThresholdQuantity::Red, ThresholdQuantity::Green,
                                         ThresholdQuantity::Blue};
const char* const kQuantityList = "opacity, lum, red, green, blue";

} // namespace

const char* thresholdQuantityName(ThresholdQuantity q)
{
    switch (q) {
    case ThresholdQuantity::Opacity: return "opacity";
    case ThresholdQuantity::Luminance: return "lum";
    case ThresholdQuantity::Red: return "red";
    case ThresholdQuantity::Green: return "green";
    case ThresholdQuantity::Blue: return "blue";
    }
    return "opacity";
}

ThresholdSpec parseThresholdSpec(const std::string& text)
{
    ThresholdSpec spec;
    const size_t colon = text.find(':');
    std::string valueText = trim(text);
    if (colon != std::string::npos) {
        const std::string name = trim(text.substr(0, colon));
        valueText = trim(text.substr(colon + 1));
        bool found = false;
        for (ThresholdQuantity q : kQuantities) {
            if (name == thresholdQuantityName(q)) spec.quantity = q, found = true;
        }
        if (!found) {
            throw UsageError("--threshold '" + text + "': unknown quantity '" + name +
                             "'; valid quantities: " + kQuantityList +
                             " (form [QUANTITY:]VALUE, e.g. 0.11 or lum:0.3)");
        }
    }
    char* end = nullptr;
    spec.value = std::strtod(valueText.c_str(), &end);
    if (valueText.empty() || end != valueText.c_str() + valueText.size() ||
        !(spec.value >= 0.0 && spec.value <= 1.0)) {
        throw UsageError("--threshold '" + text + "': the value '" + valueText +
                         "' must be a number in [0, 1] (form [QUANTITY:]VALUE with QUANTITY one of " +
                         kQuantityList + ")");
    }
    return spec;
}

std::string thresholdSpecText(ThresholdQuantity quantity, double value)
{
    if (quantity == ThresholdQuantity::Opacity) return shortest(value);
    return std::string(thresholdQuantityName(quantity)) + ":" + shortest(value);
}

std::vector<std::string> thresholdSpecTexts(const IntegratorSettings& s)
{
    std::vector<std::string> out;
    for (size_t i = 0; i < s.thresholds.size(); ++i) {
        const ThresholdQuantity q = i < s.thresholdQuantities.size() ? s.thresholdQuantities[i]
                                                                     : ThresholdQuantity::Opacity;
        out.push_back(thresholdSpecText(q, s.thresholds[i]));
    }
    return out;
}

bool hasColourThresholds(const IntegratorSettings& s)
{
    for (ThresholdQuantity q : s.thresholdQuantities) {
        if (q != ThresholdQuantity::Opacity) return true;
    }
    return false;
}

} // namespace vdbc
