/// @file MappedBytes.h
/// @brief A whole file memory-mapped read-only, for the .vdb structure checks: bytes are read
/// as they are touched, or a range's at once with populate().
#pragma once

#include "vdbc/core/Exceptions.h"
#include "vdbc/core/Text.h"

#include <algorithm>
#include <cerrno>
#include <cstdint>
#include <cstring>
#include <string>

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

namespace vdbc {

/// A whole file, memory-mapped read-only: pages are read as they are touched, or those of a
/// range at once with populate() (one call instead of a fault per page)
class MappedBytes
{
public:
    /// @throw InputError naming @a path if it cannot be opened or mapped
    explicit MappedBytes(const std::string& path)
    {
        const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
        if (fd < 0) throw InputError("cannot open " + quote(path) + ": " + std::strerror(errno));
        struct stat st {};
        if (::fstat(fd, &st) != 0) {
            const int e = errno;
            ::close(fd);
            throw InputError("cannot read " + quote(path) + ": " + std::strerror(e));
        }
        mSize = st.st_size > 0 ? uint64_t(st.st_size) : 0;
        if (mSize > 0) {
            void* p = ::mmap(nullptr, mSize, PROT_READ, MAP_PRIVATE, fd, 0);
            if (p == MAP_FAILED) {
                const int e = errno;
                ::close(fd);
                throw InputError("cannot read " + quote(path) + ": " + std::strerror(e));
            }
            mData = static_cast<const char*>(p);
        }
        ::close(fd);
    }
    ~MappedBytes()
    {
        if (mData) ::munmap(const_cast<char*>(mData), mSize);
    }
    MappedBytes(const MappedBytes&) = delete;
    MappedBytes& operator=(const MappedBytes&) = delete;

    const char* data() const { return mData; }
    uint64_t size() const { return mSize; }

    /// Read the pages of [begin, end) now (Linux 5.14 on; elsewhere they are read as touched)
    void populate(uint64_t begin, uint64_t end) const
    {
#ifdef MADV_POPULATE_READ
        const uint64_t page = uint64_t(::sysconf(_SC_PAGESIZE));
        end = std::min(end, mSize);
        if (!mData || page == 0 || begin >= end) return;
        begin -= begin % page;
        (void)::madvise(const_cast<char*>(mData) + begin, size_t(end - begin), MADV_POPULATE_READ);
#else
        (void)begin;
        (void)end;
#endif
    }

private:
    const char* mData = nullptr;
    uint64_t mSize = 0;
};

} // namespace vdbc
