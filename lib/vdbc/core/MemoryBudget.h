/// @file MemoryBudget.h
/// @brief What a request needs in memory, estimated before anything is allocated, against a
/// limit (--max-memory; default kDefaultMemoryShare of the memory available: physical memory,
/// or less under a container's or a ulimit's limit).
///
/// The estimates are upper bounds of the large buffers only (voxel arrays, image planes,
/// decompressed bytes, per-ray sample records); what they leave out is small next to them.
#pragma once

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

namespace vdbc {

/// Share of physical memory a request may take by default: one half.
constexpr double kDefaultMemoryShare = 0.5;

/// Physical memory of this machine in bytes (sysconf _SC_PHYS_PAGES, else /proc/meminfo
/// MemTotal); 0 if neither tells.
uint64_t physicalMemoryBytes();

/// The memory this process may use: the smallest of physicalMemoryBytes(), the cgroup's limit
/// (memory.max; a container) and the address-space limit (RLIMIT_AS, ulimit -v) that are set.
uint64_t availableMemoryBytes();

/// kDefaultMemoryShare of availableMemoryBytes(); 16 GiB when that is unknown.
uint64_t defaultMaxMemoryBytes();

/// Parse a --max-memory value: bytes with an optional suffix K, M, G, T (powers of 1024,
/// "8G"), or a percentage of physical memory ("50%"). @throw UsageError naming @a option.
uint64_t parseMemorySize(const std::string& text, const std::string& option = "--max-memory");

/// "3.5 GiB"
std::string formatBytes(uint64_t bytes);

/// The sum of named parts of a request (saturating: a product that overflows 64 bits counts
/// as UINT64_MAX).
class MemoryEstimate
{
public:
    /// Add @a count items of @a size bytes for @a what ("volume A voxels").
    MemoryEstimate& add(const std::string& what, uint64_t count, uint64_t size);
    uint64_t total() const { return mTotal; }

    /// @throw InputError (or UsageError with @a usage) if total() exceeds @a limit, listing
    /// the parts, the limit and how to raise it (--max-memory). @a request names what is
    /// estimated ("rendering 30000x30000").
    void check(const std::string& request, uint64_t limit, bool usage = true) const;

private:
    std::vector<std::pair<std::string, uint64_t>> mParts;
    uint64_t mTotal = 0;
};

} // namespace vdbc
