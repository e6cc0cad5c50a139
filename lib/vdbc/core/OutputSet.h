/// @file OutputSet.h
/// @brief A run's output files replaced as one set, and the check that no output overwrites
/// an input.
///
/// OutputSet: every file of a run is written into a fresh staging folder beside the target
/// (DIR.vdbc-tmp-XXXXXX, same parent, so the same file system); commit() then replaces the
/// target in one step. While the set is being written, and if the run fails or is killed at any
/// point, the target folder holds the earlier run's files, complete. After commit() it holds
/// the new set, complete.
///
/// commit(): (1) entries of the old folder that are not among the set's names (a user's own
/// files) are moved into the staging folder, so they survive; temporary files of writers
/// killed mid-write (TempFile's ".NAME.tmp...") are not, and go with the old set; (2) the staging folder and the
/// target are exchanged atomically (renameat2 RENAME_EXCHANGE; where the file system does not
/// support it, the target is renamed aside and the staging folder renamed in, two renames with
/// nothing written between them); (3) the old set, now in the staging name, is removed.
/// Staging folders of earlier runs that were killed (DIR.vdbc-tmp-* whose owning process no
/// longer exists) are removed when an OutputSet for DIR is made.
#pragma once

#include <string>
#include <utility>
#include <vector>

namespace vdbc {

class OutputSet
{
public:
    /// Stage the files of the folder @a target (created by commit() if missing; a symlink to a
    /// folder stands for that folder).
    /// @throw OutputError if the parent folder cannot be written or @a target is not a folder,
    /// or contains the current working directory (the exchange would move it).
    explicit OutputSet(std::string target);
    /// Removes the staging folder unless committed.
    ~OutputSet();
    OutputSet(const OutputSet&) = delete;
    OutputSet& operator=(const OutputSet&) = delete;

    const std::string& target() const { return mTarget; }
    /// The staging folder: write every output below it.
    const std::string& staging() const { return mStaging; }
    /// The staging path of output @a relative ("render.exr", "preview/A.png"); creates the
    /// folders on the way. Records the first path component as one of the set's names.
    std::string path(const std::string& relative);

    /// Replace the target by the staged set (see @file). @throw OutputError, the target
    /// unchanged, if a step before the exchange fails.
    void commit();

    /// Test hook: called before each step of commit() with its name ("move-foreign",
    /// "exchange", "remove-old"); a hook that throws simulates a failure at that point.
    void setFailureHook(void (*hook)(const char* step)) { mHook = hook; }

private:
    std::string mTarget;
    std::string mStaging;
    std::vector<std::string> mNames; ///< first path components of the set's files
    bool mCommitted = false;
    void (*mHook)(const char*) = nullptr;
};

/// Remove the staging folders DIR.vdbc-tmp-* beside @a target whose owner process (the
/// number after the prefix) is gone: no such process, a zombie, or (Linux) a process that
/// started after the folder last changed (the number reused). @return how many were removed.
int removeStaleStaging(const std::string& target);

/// One file a run reads, and why ("volume A", "--tf", "the data file named by 'x.nhdr'").
struct InputFile
{
    std::string role;
    std::string path;
};

/// @throw OutputError naming both files if any output @a outDir / @a outputs[i] is the same
/// file as an input, or a folder (such as preview, which an OutputSet replaces whole) that
/// holds one: by canonical path (symlinks resolved, also through a symlinked subfolder), or by
/// device and inode where both exist (hard links).
/// Also @throw OutputError if a subfolder of @a outDir that an output goes to is a symlink
/// that leads outside @a outDir (outputs would be written through it).
void checkInputsSpared(const std::vector<InputFile>& inputs, const std::string& outDir,
                       const std::vector<std::string>& outputs);

} // namespace vdbc
