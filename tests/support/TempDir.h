/// @file TempDir.h
/// @brief A unique scratch folder for one test, removed with everything in it at destruction.
///
/// @code
/// vdbc::test::TempDir dir;                 // /tmp/vdbc_test_XXXXXX
/// std::string p = dir.file("a.raw");       // dir.path() + "/a.raw"
/// vdbc::test::writeFile(p, bytes);
/// @endcode
#pragma once

#include <cstdlib>
#include <stdlib.h> // mkdtemp
#include <filesystem>
#include <fstream>
#include <iterator>
#include <stdexcept>
#include <string>
#include <system_error>
#include <vector>

namespace vdbc {
namespace test {

class TempDir
{
public:
    /// Create a new folder /tmp/<prefix>XXXXXX (mkdtemp: unique even across processes).
    explicit TempDir(const std::string& prefix = "vdbc_test_")
    {
        std::string templ = "/tmp/" + prefix + "XXXXXX";
        std::vector<char> buf(templ.begin(), templ.end());
        buf.push_back('\0');
        if (!::mkdtemp(buf.data())) throw std::runtime_error("TempDir: mkdtemp failed for " + templ);
        mPath = buf.data();
    }
    ~TempDir()
    {
        std::error_code ec;
        // Make everything removable again (tests may chmod files to 000).
        for (auto it = std::filesystem::recursive_directory_iterator(mPath, ec);
             !ec && it != std::filesystem::recursive_directory_iterator(); it.increment(ec)) {
            std::filesystem::permissions(it->path(), std::filesystem::perms::owner_all,
                                         std::filesystem::perm_options::add, ec);
        }
        std::filesystem::remove_all(mPath, ec);
    }
    TempDir(const TempDir&) = delete;
    TempDir& operator=(const TempDir&) = delete;

    const std::string& path() const { return mPath; }
    /// Path of @a name inside the folder (the file is not created).
    std::string file(const std::string& name) const { return mPath + "/" + name; }

private:
    std::string mPath;
};

/// Write @a size bytes at @a data to @a path (truncating); throws on failure.
inline void writeFile(const std::string& path, const void* data, size_t size)
{
    std::ofstream out(path, std::ios::binary | std::ios::trunc);
    out.write(static_cast<const char*>(data), static_cast<std::streamsize>(size));
    if (!out) throw std::runtime_error("writeFile: cannot write " + path);
}

inline void writeFile(const std::string& path, const std::string& text)
{
    writeFile(path, text.data(), text.size());
}

inline void writeFile(const std::string& path, const std::vector<unsigned char>& bytes)
{
    writeFile(path, bytes.data(), bytes.size());
}

/// The whole content of @a path; throws if it cannot be read.
inline std::string readFile(const std::string& path)
{
    std::ifstream in(path, std::ios::binary);
    if (!in) throw std::runtime_error("readFile: cannot open " + path);
    return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

} // namespace test
} // namespace vdbc
