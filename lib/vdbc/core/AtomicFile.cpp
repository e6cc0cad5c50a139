#include "vdbc/core/AtomicFile.h"

#include "vdbc/core/Exceptions.h"

#include <atomic>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <unistd.h>

namespace vdbc {

namespace fs = std::filesystem;

TempFile::TempFile(std::string finalPath) : mFinalPath(std::move(finalPath))
{
    static std::atomic<unsigned> sCounter{0}; // distinguishes temporaries within one process
    fs::path p(mFinalPath);
    fs::path dir = p.has_parent_path() ? p.parent_path() : fs::path(".");
    std::error_code ec;
    if (!fs::is_directory(dir, ec)) {
        throw OutputError("output folder '" + dir.string() + "' does not exist");
    }
    if (::access(dir.c_str(), W_OK) != 0) {
        throw OutputError("output folder '" + dir.string() + "' is not writable: " +
                          std::strerror(errno));
    }
    mTempPath = (dir / ("." + p.filename().string() + ".tmp" + std::to_string(::getpid()) + "_" +
                        std::to_string(sCounter++)))
                    .string();
}

TempFile::~TempFile()
{
    if (!mCommitted) std::remove(mTempPath.c_str());
}

void TempFile::commit()
{
    if (std::rename(mTempPath.c_str(), mFinalPath.c_str()) != 0) {
        const std::string why = std::strerror(errno);
        std::remove(mTempPath.c_str());
        throw OutputError("cannot write '" + mFinalPath + "': " + why);
    }
    mCommitted = true;
}

void writeTextFile(const std::string& path, const std::string& text)
{
    TempFile tmp(path);
    {
        std::ofstream f(tmp.path(), std::ios::binary);
        f << text;
        f.flush();
        if (!f) throw OutputError("cannot write '" + path + "'");
    }
    tmp.commit();
}

} // namespace vdbc
