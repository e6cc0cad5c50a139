/// @file FuzzSupport.h
/// @brief Shared by the fuzz targets: a scratch file per process for the input bytes (the
/// loaders read files), and the rule that only vdbc's typed errors may escape.
#pragma once

#include <vdbc/core/Exceptions.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <sys/stat.h>
#include <unistd.h>

namespace vdbc_fuzz {

/// A folder of this process in /dev/shm (or /tmp), made once.
inline const std::string& scratchDir()
{
    static const std::string dir = [] {
        std::string base = ::access("/dev/shm", W_OK) == 0 ? "/dev/shm" : "/tmp";
        std::string d = base + "/vdbc_fuzz_" + std::to_string(::getpid());
        ::mkdir(d.c_str(), 0700);
        return d;
    }();
    return dir;
}

/// Write @a size bytes at @a data to scratchDir()/@a name; return its path.
inline std::string writeScratch(const std::string& name, const uint8_t* data, size_t size)
{
    const std::string p = scratchDir() + "/" + name;
    std::FILE* f = std::fopen(p.c_str(), "wb");
    if (!f) std::abort();
    if (size) std::fwrite(data, 1, size, f);
    std::fclose(f);
    return p;
}

/// Run @a fn: vdbc::Error (a refused input) is the expected way to fail; any other exception
/// is a finding (abort, so that libFuzzer keeps the input).
template<class F>
void expectOnlyVdbcErrors(F&& fn)
{
    try {
        fn();
    } catch (const vdbc::Error&) {
    } catch (const std::exception& e) {
        std::fprintf(stderr, "unexpected exception: %s\n", e.what());
        std::abort();
    }
}

} // namespace vdbc_fuzz
