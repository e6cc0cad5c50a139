/// @file InputChecks.cpp
/// @brief checkVoxelGeometry(), checkRegularFile(), readTextFile(), escapeForMessage().

#include "vdbc/core/InputChecks.h"

#include "vdbc/core/Exceptions.h"

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fcntl.h>
#include <sstream>
#include <sys/stat.h>
#include <unistd.h>

namespace vdbc {

namespace {

std::string num(double v)
{
    std::ostringstream s;
    s.precision(17);
    s << v;
    return s.str();
}

std::string triple(const std::array<double, 3>& v)
{
    return num(v[0]) + ", " + num(v[1]) + ", " + num(v[2]);
}

} // namespace

std::string voxelGeometryProblem(const std::array<double, 3>& spacing,
                                 const std::array<double, 3>& origin)
{
    for (int a = 0; a < 3; ++a) {
        const double s = spacing[a];
        if (!(s >= kMinVoxelSize && s <= kMaxVoxelSize)) {
            return "voxel size " + triple(spacing) +
                   " is outside the supported range: each axis must be finite and in [" +
                   num(kMinVoxelSize) + ", " + num(kMaxVoxelSize) +
                   "] world units (give the spacing in another unit)";
        }
    }
    for (int a = 0; a < 3; ++a) {
        const double o = origin[a];
        if (!(std::abs(o) <= kMaxOrigin) || !(std::abs(o) <= kMaxOriginInVoxels * spacing[a])) {
            return "origin " + triple(origin) +
                   " is outside the supported range: each component must be finite, at most " +
                   num(kMaxOrigin) + " in magnitude and at most 2^40 voxels (here " +
                   num(kMaxOriginInVoxels * spacing[a]) + " world units) from 0";
        }
    }
    return std::string();
}

void checkVoxelGeometry(const std::string& where, const std::string& field,
                        const std::array<double, 3>& spacing, const std::array<double, 3>& origin)
{
    const std::string problem = voxelGeometryProblem(spacing, origin);
    if (!problem.empty()) throw InputError(where + ": " + field + ": " + problem);
}

void checkRegularFile(const std::string& path, const std::string& role)
{
    const std::string what = "'" + path + "'" + (role.empty() ? "" : " (" + role + ")");
    struct stat st{};
    if (::stat(path.c_str(), &st) != 0) {
        const int err = errno;
        if (err == ENOENT) {
            // A dangling symlink or a missing file; lstat tells which
            struct stat lst{};
            if (::lstat(path.c_str(), &lst) == 0 && S_ISLNK(lst.st_mode)) {
                throw InputError("cannot open " + what + ": it is a symbolic link to a file that does not exist");
            }
            throw InputError("cannot open " + what + ": no such file");
        }
        if (err == ELOOP) throw InputError("cannot open " + what + ": a loop of symbolic links");
        throw InputError("cannot open " + what + ": " + std::strerror(err));
    }
    if (S_ISDIR(st.st_mode)) throw InputError("cannot open " + what + ": it is a folder, not a file");
    if (!S_ISREG(st.st_mode)) {
        const char* kind = S_ISFIFO(st.st_mode) ? "a FIFO (named pipe)"
                         : S_ISCHR(st.st_mode)  ? "a character device"
                         : S_ISBLK(st.st_mode)  ? "a block device"
                         : S_ISSOCK(st.st_mode) ? "a socket" : "not a regular file";
        throw InputError("cannot read " + what + ": it is " + std::string(kind) +
                         "; only regular files are read");
    }
    if (::access(path.c_str(), R_OK) != 0) {
        throw InputError("cannot open " + what + ": " + std::strerror(errno));
    }
}

std::string readTextFile(const std::string& path, const std::string& role, uint64_t maxBytes)
{
    checkRegularFile(path, role);
    const std::string what = "'" + path + "'" + (role.empty() ? "" : " (" + role + ")");
    // O_NONBLOCK: a file replaced by a FIFO after the check still cannot block the open
    const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NONBLOCK);
    if (fd < 0) throw InputError("cannot open " + what + ": " + std::strerror(errno));
    struct stat st{};
    if (::fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) {
        ::close(fd);
        throw InputError("cannot read " + what + ": not a regular file");
    }
    if (uint64_t(st.st_size) > maxBytes) {
        ::close(fd);
        throw InputError("cannot read " + what + ": it holds " + std::to_string(st.st_size) +
                         " bytes, more than the " + std::to_string(maxBytes) +
                         " a text file may hold");
    }
    std::string text;
    char buf[65536];
    for (;;) {
        const ssize_t n = ::read(fd, buf, sizeof buf);
        if (n < 0 && errno == EINTR) continue;
        if (n < 0) {
            const int err = errno;
            ::close(fd);
            throw InputError("cannot read " + what + ": " + std::strerror(err));
        }
        if (n == 0) break;
        if (text.size() + size_t(n) > maxBytes) {
            ::close(fd);
            throw InputError("cannot read " + what + ": it grew beyond the " +
                             std::to_string(maxBytes) + " bytes a text file may hold");
        }
        text.append(buf, size_t(n));
    }
    ::close(fd);
    return text;
}

std::string escapeForMessage(const std::string& text, size_t maxBytes)
{
    std::string out;
    const size_t n = std::min(text.size(), maxBytes);
    for (size_t i = 0; i < n; ++i) {
        const unsigned char c = static_cast<unsigned char>(text[i]);
        if (c >= 0x20 && c < 0x7f) {
            out.push_back(char(c));
        } else {
            char hex[8];
            std::snprintf(hex, sizeof hex, "\\x%02X", c);
            out += hex;
        }
    }
    if (text.size() > maxBytes) out += "... (" + std::to_string(text.size()) + " bytes)";
    return out;
}

} // namespace vdbc
