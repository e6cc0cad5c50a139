/// @file MetricSelection.cpp
/// @brief The metric groups' names and the --metrics list parser (Render.h). Kept apart from
/// the render so that the parser links without the render dispatch (fuzz/fuzz_specs).
#include "vdbc/render/Render.h"

#include "vdbc/core/Exceptions.h"
#include "vdbc/core/Text.h"

namespace vdbc {

namespace {

// The groups in canonical order, and what each selects
struct GroupName
{
    const char* name;
    bool MetricSelection::*flag; // null: image (always)
};
const GroupName kGroups[] = {{"image", nullptr},
                             {"samples", &MetricSelection::samples},
                             {"range", &MetricSelection::range},
                             {"span", &MetricSelection::span},
                             {"tau", &MetricSelection::tau}};

} // namespace

std::vector<std::string> MetricSelection::groups() const
{
    std::vector<std::string> out;
    for (const GroupName& g : kGroups) {
        if (!g.flag || this->*g.flag) out.push_back(g.name);
    }
    return out;
}

std::vector<std::string> metricGroupNames()
{
    std::vector<std::string> out;
    for (const GroupName& g : kGroups) out.push_back(g.name);
    out.push_back("all");
    return out;
}

MetricSelection parseMetricSelection(const std::string& list)
{
    const std::string valid = join(metricGroupNames(), ", ");
    if (trim(list).empty()) {
        throw UsageError("--metrics '" + list + "' names no metric group; valid choices: " + valid);
    }
    MetricSelection m = MetricSelection::imageOnly();
    size_t start = 0;
    for (int index = 1;; ++index) {
        const size_t comma = list.find(',', start);
        const std::string item =
            trim(list.substr(start, comma == std::string::npos ? std::string::npos : comma - start));
        if (item.empty()) {
            throw UsageError("--metrics '" + list + "' has an empty item (number " +
                             std::to_string(index) + "); valid choices: " + valid);
        }
        if (item == "all") {
            m = MetricSelection::all();
        } else {
            bool known = false;
            for (const GroupName& g : kGroups) {
                if (item != g.name) continue;
                known = true;
                if (g.flag) m.*g.flag = true;
            }
            if (!known) {
                throw UsageError("--metrics '" + list + "': unknown metric group '" + item +
                                 "'" + didYouMean(item, metricGroupNames()) +
                                 "; valid choices: " + valid);
            }
        }
        if (comma == std::string::npos) break;
        start = comma + 1;
    }
    return m;
}

} // namespace vdbc
