/// @file OutputSet.cpp
/// @brief OutputSet, removeStaleStaging(), checkInputsSpared().

#include "vdbc/core/OutputSet.h"

#include "vdbc/core/Text.h"

#include "vdbc/core/Exceptions.h"

#include <algorithm>
#include <cerrno>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fcntl.h>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <sys/stat.h>
#include <unistd.h>
#ifdef __linux__
#include <sys/syscall.h>
#include <linux/fs.h>
#endif

namespace vdbc {

namespace fs = std::filesystem;

namespace {

constexpr const char* kStagingTag = ".vdbc-tmp-";

/// The target without trailing slashes ("out/" -> "out"), so that DIR + suffix is a sibling.
std::string normalTarget(std::string t)
{
    while (t.size() > 1 && t.back() == '/') t.pop_back();
    return t;
}

/// Atomically exchange two paths; false (errno set) where the kernel or file system cannot.
bool exchangePaths(const std::string& a, const std::string& b)
{
#if defined(__linux__) && defined(SYS_renameat2) && defined(RENAME_EXCHANGE)
    return ::syscall(SYS_renameat2, AT_FDCWD, a.c_str(), AT_FDCWD, b.c_str(), RENAME_EXCHANGE) == 0;
#else
    errno = ENOSYS;
    return false;
#endif
}

bool isInside(const fs::path& p, const fs::path& dir)
{
    auto d = dir.begin(), e = dir.end();
    auto i = p.begin();
    for (; d != e; ++d, ++i) {
        if (i == p.end() || *i != *d) return false;
    }
    return true;
}

/// Whether process @a pid may still be the live owner of the staging folder @a staging: it
/// exists, is not a zombie (a killed run whose parent has not reaped it yet writes nothing),
/// and (Linux) started before the folder was last changed (else its number was reused by
/// another process after the owner died)
bool mayStillWrite(pid_t pid, const fs::path& staging)
{
    if (::kill(pid, 0) != 0 && errno != EPERM) return false;
#ifdef __linux__
    std::ifstream in("/proc/" + std::to_string(pid) + "/stat");
    std::string line;
    if (!std::getline(in, line)) return true;
    // pid (comm) state ppid ... field 22 starttime (clock ticks after boot); comm may hold spaces
    const size_t close = line.rfind(')');
    if (close == std::string::npos) return true;
    std::istringstream fields(line.substr(close + 1));
    std::string state, skip;
    unsigned long long start = 0;
    fields >> state;
    if (state == "Z" || state == "X") return false;
    for (int f = 4; f < 22 && fields >> skip; ++f) {
    }
    if (!(fields >> start)) return true;
    // Boot time (seconds since the epoch) from /proc/stat's btime
    std::ifstream stat("/proc/stat");
    long long boot = -1;
    for (std::string key; stat >> key;) {
        if (key == "btime") {
            stat >> boot;
            break;
        }
        std::getline(stat, key);
    }
    const long ticks = ::sysconf(_SC_CLK_TCK);
    struct stat st{};
    if (boot < 0 || ticks <= 0 || ::stat(staging.c_str(), &st) != 0) return true;
    const double started = double(boot) + double(start) / double(ticks);
    // (one second of slack: btime is whole seconds)
    return started <= double(st.st_mtime) + 1.0;
#else
    (void)staging;
    return true;
#endif
}

} // namespace

int removeStaleStaging(const std::string& targetIn)
{
    const fs::path target(normalTarget(targetIn));
    const fs::path parent = target.has_parent_path() ? target.parent_path() : fs::path(".");
    const std::string prefix = target.filename().string() + kStagingTag;
    int removed = 0;
    std::error_code ec;
    for (fs::directory_iterator it(parent, ec), end; !ec && it != end; it.increment(ec)) {
        const std::string name = it->path().filename().string();
        if (name.compare(0, prefix.size(), prefix) != 0) continue;
        // DIR.vdbc-tmp-PID-XXXXXX: stale when process PID can no longer write to it
        const long pid = std::strtol(name.c_str() + prefix.size(), nullptr, 10);
        if (pid > 0 && mayStillWrite(pid_t(pid), it->path())) continue;
        std::error_code rm;
        fs::remove_all(it->path(), rm);
        if (!rm) ++removed;
    }
    return removed;
}

OutputSet::OutputSet(std::string target) : mTarget(normalTarget(std::move(target)))
{
    if (mTarget.empty()) throw OutputError("no output folder given");
    std::error_code ec;
    // A target that is a symlink: the folder it leads to is replaced, the link stays
    if (fs::is_symlink(fs::symlink_status(mTarget, ec))) mTarget = fs::canonical(mTarget, ec).string();
    const fs::file_status st = fs::status(mTarget, ec);
    if (fs::exists(st) && !fs::is_directory(st)) {
        throw OutputError("output folder " + quote(mTarget) + " exists and is not a folder");
    }
    // The exchange moves the folder itself: refuse one that holds the working directory
    const fs::path cwd = fs::current_path(ec);
    const fs::path canon = fs::weakly_canonical(fs::absolute(mTarget, ec), ec);
    if (!cwd.empty() && isInside(cwd, canon)) {
        throw OutputError("output folder " + quote(mTarget) + " is the current folder or holds it; "
                          "give a folder of its own for the results (e.g. -o out)");
    }
    removeStaleStaging(mTarget);
    const std::string tmpl = mTarget + kStagingTag + std::to_string(::getpid()) + "-XXXXXX";
    std::vector<char> buf(tmpl.begin(), tmpl.end());
    buf.push_back('\0');
    if (!::mkdtemp(buf.data())) {
        throw OutputError("cannot create a staging folder beside " + quote(mTarget) + " (" +
                          tmpl + "): " + std::strerror(errno));
    }
    mStaging = buf.data();
}

OutputSet::~OutputSet()
{
    if (!mCommitted && !mStaging.empty()) {
        std::error_code ec;
        fs::remove_all(mStaging, ec);
    }
}

std::string OutputSet::path(const std::string& relative)
{
    const fs::path rel(relative);
    if (rel.empty() || rel.is_absolute() || *rel.begin() == "..") {
        throw OutputError("output name " + quote(relative) + " is not a path inside the output folder");
    }
    const std::string first = rel.begin()->string();
    if (std::find(mNames.begin(), mNames.end(), first) == mNames.end()) mNames.push_back(first);
    const fs::path p = fs::path(mStaging) / rel;
    std::error_code ec;
    if (p.has_parent_path()) fs::create_directories(p.parent_path(), ec);
    if (ec) throw OutputError("cannot create " + quote(p.parent_path().string()) + ": " + ec.message());
    return p.string();
}

void OutputSet::commit()
{
    auto step = [&](const char* name) {
        if (mHook) mHook(name);
    };
    std::error_code ec;
    const bool had = fs::exists(mTarget, ec);
    // The user's files moved into the staging folder, moved back if a later step fails
    std::vector<std::string> moved;
    auto moveBack = [&] {
        for (const std::string& name : moved) {
            std::error_code back;
            fs::rename(fs::path(mStaging) / name, fs::path(mTarget) / name, back);
        }
    };
    try {
        if (had) {
            // (1) a user's own files in the old folder go with the new set
            step("move-foreign");
            for (fs::directory_iterator it(mTarget, ec), end; !ec && it != end; it.increment(ec)) {
                const std::string name = it->path().filename().string();
                if (std::find(mNames.begin(), mNames.end(), name) != mNames.end()) continue;
                // A temporary file of a writer killed mid-write (TempFile: ".NAME.tmpPID_...")
                // goes with the old set
                if (name.size() > 1 && name[0] == '.' && name.find(".tmp") != std::string::npos) continue;
                const fs::path to = fs::path(mStaging) / name;
                if (fs::exists(fs::symlink_status(to))) continue; // (a name the set also writes)
                std::error_code mv;
                fs::rename(it->path(), to, mv);
                if (mv) {
                    throw OutputError("cannot keep " + quote(it->path().string()) + " while replacing " +
                                      quote(mTarget) + ": " + mv.message() + " (the earlier results are unchanged)");
                }
                moved.push_back(name);
            }
            if (ec) throw OutputError("cannot list " + quote(mTarget) + ": " + ec.message());
        }
        // (2) one step: exchange, or (no RENAME_EXCHANGE) aside + in
        step("exchange");
        if (!had) {
            if (::rename(mStaging.c_str(), mTarget.c_str()) != 0) {
                throw OutputError("cannot rename " + quote(mStaging) + " to " + quote(mTarget) + ": " +
                                  std::strerror(errno));
            }
            mCommitted = true;
            return;
        }
        if (!exchangePaths(mStaging, mTarget)) {
            const std::string aside = mStaging + ".old";
            if (::rename(mTarget.c_str(), aside.c_str()) != 0) {
                throw OutputError("cannot move " + quote(mTarget) + " aside: " + std::strerror(errno));
            }
            if (::rename(mStaging.c_str(), mTarget.c_str()) != 0) {
                const int err = errno;
                ::rename(aside.c_str(), mTarget.c_str()); // put the earlier results back
                throw OutputError("cannot rename " + quote(mStaging) + " to " + quote(mTarget) + ": " +
                                  std::strerror(err));
            }
            if (::rename(aside.c_str(), mStaging.c_str()) != 0) mStaging = aside;
        }
    } catch (...) {
        moveBack();
        throw;
    }
    mCommitted = true;
    // (3) the old set; a failure here leaves a stale staging folder, removed by a later run
    step("remove-old");
    fs::remove_all(mStaging, ec);
}

void checkInputsSpared(const std::vector<InputFile>& inputs, const std::string& outDir,
                       const std::vector<std::string>& outputs)
{
    std::error_code ec;
    const fs::path dir = fs::weakly_canonical(fs::absolute(outDir, ec), ec);
    // Subfolders the outputs go to must not lead outside the folder
    for (const std::string& out : outputs) {
        const fs::path rel(out);
        fs::path sub = fs::path(outDir);
        for (auto it = rel.begin(); std::next(it) != rel.end(); ++it) {
            sub /= *it;
            if (fs::is_symlink(fs::symlink_status(sub, ec))) {
                const fs::path real = fs::weakly_canonical(sub, ec);
                if (!isInside(real, dir)) {
                    throw OutputError(quote(sub.string()) + " is a symbolic link to " + quote(real.string()) +
                                      ", outside the output folder " + quote(outDir) +
                                      ": outputs are never written through it; remove the link");
                }
            }
        }
    }
    for (const InputFile& in : inputs) {
        if (in.path.empty()) continue;
        const fs::path inCanon = fs::weakly_canonical(fs::absolute(in.path, ec), ec);
        struct stat inSt{};
        const bool inExists = ::stat(in.path.c_str(), &inSt) == 0;
        for (const std::string& out : outputs) {
            const fs::path o = fs::path(outDir) / out;
            // The file itself, or anything inside it when it is a folder the set replaces
            bool same = isInside(inCanon, fs::weakly_canonical(fs::absolute(o, ec), ec));
            struct stat outSt{};
            if (!same && inExists && ::stat(o.c_str(), &outSt) == 0) {
                same = outSt.st_dev == inSt.st_dev && outSt.st_ino == inSt.st_ino;
            }
            if (same) {
                throw OutputError("output " + quote(o.string()) + " would overwrite " + in.role + " " +
                                  quote(in.path) + ": choose another -o DIR or move the input");
            }
        }
    }
}

} // namespace vdbc
