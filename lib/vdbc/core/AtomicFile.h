/// @file AtomicFile.h
/// @brief Write-to-temporary-then-rename, so that a failed run never destroys an earlier result.
///
/// Every writer in vdbc writes to tempPathFor(final) and calls commit() only after the file is
/// complete. A TempFile that is destroyed without commit() removes its temporary file.
#pragma once

#include <string>

namespace vdbc {

class TempFile
{
public:
    /// @throw OutputError if the folder of @a finalPath does not exist or is not writable.
    explicit TempFile(std::string finalPath);
    ~TempFile();
    TempFile(const TempFile&) = delete;
    TempFile& operator=(const TempFile&) = delete;

    /// The path to write to (in the same folder as the final path, so rename is atomic).
    const std::string& path() const { return mTempPath; }
    const std::string& finalPath() const { return mFinalPath; }

    /// Rename the temporary file onto the final path.
    /// @throw OutputError if the rename fails (the temporary file is removed).
    void commit();

private:
    std::string mFinalPath;
    std::string mTempPath;
    bool mCommitted = false;
};

/// Write @a text to @a path through a TempFile. @throw OutputError naming the file.
void writeTextFile(const std::string& path, const std::string& text);

} // namespace vdbc
