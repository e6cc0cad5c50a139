/// @file MemoryBudget.cpp
/// @brief physicalMemoryBytes(), parseMemorySize(), MemoryEstimate.

#include "vdbc/core/MemoryBudget.h"

#include "vdbc/core/Exceptions.h"

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <limits>
#include <sstream>
#include <sys/resource.h>
#include <unistd.h>

namespace vdbc {

uint64_t physicalMemoryBytes()
{
    const long pages = ::sysconf(_SC_PHYS_PAGES);
    const long pageSize = ::sysconf(_SC_PAGE_SIZE);
    if (pages > 0 && pageSize > 0) return uint64_t(pages) * uint64_t(pageSize);
    std::ifstream in("/proc/meminfo");
    for (std::string key; in >> key;) {
        uint64_t kb = 0;
        if (key == "MemTotal:" && in >> kb) return kb * 1024;
        in.ignore(std::numeric_limits<std::streamsize>::max(), '\n');
    }
    return 0;
}

uint64_t availableMemoryBytes()
{
    uint64_t m = physicalMemoryBytes();
    auto lower = [&](uint64_t v) {
        if (v > 0 && (m == 0 || v < m)) m = v;
    };
    // A container's memory limit (cgroup v2, then v1): "max" or a number of bytes
    for (const char* f : {"/sys/fs/cgroup/memory.max", "/sys/fs/cgroup/memory/memory.limit_in_bytes"}) {
        std::ifstream in(f);
        uint64_t v = 0;
        if (in >> v) lower(v);
    }
    // The process's address-space limit (ulimit -v)
    struct rlimit rl{};
    if (::getrlimit(RLIMIT_AS, &rl) == 0 && rl.rlim_cur != RLIM_INFINITY) lower(uint64_t(rl.rlim_cur));
    return m;
}

uint64_t defaultMaxMemoryBytes()
{
    const uint64_t avail = availableMemoryBytes();
    if (avail == 0) return uint64_t(16) << 30;
    return uint64_t(double(avail) * kDefaultMemoryShare);
}

uint64_t parseMemorySize(const std::string& text, const std::string& option)
{
    auto bad = [&]() {
        return UsageError(option + " '" + text + "' is not a memory size: give bytes with an "
                          "optional K, M, G or T suffix (8G) or a share of physical memory (50%)");
    };
    if (text.empty()) throw bad();
    errno = 0;
    char* end = nullptr;
    const double v = std::strtod(text.c_str(), &end);
    if (errno != 0 || end == text.c_str() || !(v > 0.0) || !std::isfinite(v)) throw bad();
    const std::string suffix(end);
    double bytes = 0.0;
    if (suffix == "%") {
        if (v > 100.0) throw bad();
        bytes = double(physicalMemoryBytes()) * v / 100.0;
    } else {
        double unit = 1.0;
        if (suffix.empty() || suffix == "B") unit = 1.0;
        else if (suffix == "K" || suffix == "k") unit = 1024.0;
        else if (suffix == "M" || suffix == "m") unit = 1024.0 * 1024.0;
        else if (suffix == "G" || suffix == "g") unit = 1024.0 * 1024.0 * 1024.0;
        else if (suffix == "T" || suffix == "t") unit = 1024.0 * 1024.0 * 1024.0 * 1024.0;
        else throw bad();
        bytes = v * unit;
    }
    if (!(bytes >= 1.0) || bytes >= 1.8e19) throw bad();
    return uint64_t(bytes);
}

std::string formatBytes(uint64_t bytes)
{
    static const char* units[] = {"bytes", "KiB", "MiB", "GiB", "TiB", "PiB", "EiB"};
    double v = double(bytes);
    int u = 0;
    while (v >= 1024.0 && u < 6) {
        v /= 1024.0;
        ++u;
    }
    std::ostringstream s;
    s.precision(u == 0 ? 0 : 3);
    s << std::fixed << v;
    std::string out = s.str();
    if (u > 0) { // trim zeros: "3.500" -> "3.5"
        while (!out.empty() && out.back() == '0') out.pop_back();
        if (!out.empty() && out.back() == '.') out.pop_back();
    }
    return out + " " + units[u];
}

MemoryEstimate& MemoryEstimate::add(const std::string& what, uint64_t count, uint64_t size)
{
    uint64_t bytes = 0;
    if (__builtin_mul_overflow(count, size, &bytes)) bytes = UINT64_MAX;
    mParts.emplace_back(what, bytes);
    if (__builtin_add_overflow(mTotal, bytes, &mTotal)) mTotal = UINT64_MAX;
    return *this;
}

void MemoryEstimate::check(const std::string& request, uint64_t limit, bool usage) const
{
    if (mTotal <= limit) return;
    std::string parts;
    for (const auto& [what, bytes] : mParts) {
        if (bytes == 0) continue;
        parts += (parts.empty() ? "" : ", ") + what + " " + formatBytes(bytes);
    }
    const std::string msg = request + " needs at least " + formatBytes(mTotal) + " (" + parts +
                            "), more than the memory limit of " + formatBytes(limit) +
                            " (--max-memory; default " + std::to_string(int(kDefaultMemoryShare * 100)) +
                            "% of the " + formatBytes(availableMemoryBytes()) + " available)";
    if (usage) throw UsageError(msg);
    throw InputError(msg);
}

} // namespace vdbc
