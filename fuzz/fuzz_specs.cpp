/// The algorithm-spec, metric-group and vector-metric list parsers: the input split at its
/// first two newlines into the three texts. A spec that parses must parse back from its
/// canonical form (no error) to the same canonical form.
#include "FuzzSupport.h"

#include <vdbc/compare/VectorMetrics.h>
#include <vdbc/render/Render.h>
#include <vdbc/scene/Algorithm.h>

#include <optional>

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size)
{
    const std::string all(reinterpret_cast<const char*>(data), size);
    const size_t a = all.find('\n');
    const size_t b = a == std::string::npos ? a : all.find('\n', a + 1);
    const std::string spec = all.substr(0, a);
    const std::string groups = a == std::string::npos ? "" : all.substr(a + 1, b == std::string::npos ? b : b - a - 1);
    const std::string vectors = b == std::string::npos ? "" : all.substr(b + 1);
    std::optional<vdbc::AlgorithmSpec> parsed;
    vdbc_fuzz::expectOnlyVdbcErrors([&] { parsed = vdbc::parseAlgorithmSpec(spec); });
    if (parsed) { // the canonical form of a valid spec is valid: any error is a finding
        const std::string canonical = parsed->canonical();
        try {
            if (vdbc::parseAlgorithmSpec(canonical).canonical() != canonical) std::abort();
        } catch (const std::exception& e) {
            std::fprintf(stderr, "canonical form '%s' refused: %s\n", canonical.c_str(), e.what());
            std::abort();
        }
    }
    vdbc_fuzz::expectOnlyVdbcErrors([&] { (void)vdbc::parseMetricSelection(groups); });
    vdbc_fuzz::expectOnlyVdbcErrors([&] {
        for (const vdbc::VectorMetricSpec& m : vdbc::parseVectorMetrics(vectors)) (void)m.canonical();
    });
    return 0;
}
