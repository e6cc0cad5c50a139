/// @file LoaderSupport.cpp
/// @brief The file helpers of LoaderSupport.h.

#include "vdbc/io/LoaderSupport.h"

#include <cstdio>
#include <filesystem>

#include <sys/types.h>
#include <unistd.h>

namespace vdbc {
namespace loader {

namespace fs = std::filesystem;

uint64_t fileSize(const std::string& path)
{
    std::error_code ec;
    const auto size = fs::file_size(path, ec);
    if (ec) throw InputError("cannot read the size of " + quote(path) + ": " + ec.message());
    return static_cast<uint64_t>(size);
}

void readInto(const std::string& path, uint64_t offset, uint64_t count, unsigned char* dst)
{
    std::FILE* f = std::fopen(path.c_str(), "rb");
    if (!f) throw InputError("cannot open " + quote(path) + ": " + std::strerror(errno));
    const bool ok = ::fseeko(f, static_cast<off_t>(offset), SEEK_SET) == 0 &&
                    std::fread(dst, 1, count, f) == count;
    const int err = errno;
    std::fclose(f);
    if (!ok) {
        throw InputError("cannot read " + std::to_string(count) + " bytes at offset " +
                         std::to_string(offset) + " of " + quote(path) + ": " +
                         (err ? std::strerror(err) : "the file is shorter"));
    }
}

std::vector<unsigned char> readBytes(const std::string& path, uint64_t offset, uint64_t count)
{
    std::vector<unsigned char> bytes(count);
    readInto(path, offset, count, bytes.data());
    return bytes;
}

std::string siblingPath(const std::string& headerPath, const std::string& name)
{
    const fs::path p(name);
    if (p.is_absolute()) return name;
    return (fs::path(headerPath).parent_path() / p).string();
}

uint64_t defaultMaxVoxels()
{
    const long pages = ::sysconf(_SC_PHYS_PAGES);
    const long pageSize = ::sysconf(_SC_PAGE_SIZE);
    if (pages <= 0 || pageSize <= 0) return uint64_t(1) << 31; // unknown: 2^31 voxels (16 GiB)
    return uint64_t(pages) * uint64_t(pageSize) / 2 / 8;
}

} // namespace loader
} // namespace vdbc
