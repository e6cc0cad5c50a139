/// @file main.cpp
/// @brief The vdb_compare command: options -> vdbc::runJob -> files, table and exit code.
///
/// The only place where exceptions become messages and exit codes (README "Exit codes"):
/// 0 pass, 1 warning, 2 failure (the gates' level, as OIIO's idiff's), 3 usage error, 4 input
/// error, 5 output error, 6 internal error.
///
/// Test hook, for the tests only (never set it in use): with VDBC_TEST_INTERNAL_ERROR in the
/// environment a compare or render run throws a plain std::exception after parsing, so that
/// exit code 6 has a test.

#include <vdbc/cli/Options.h>
#include <vdbc/core/Exceptions.h>
#include <vdbc/pipeline/ProbeRun.h>
#include <vdbc/pipeline/TileRun.h>
#include <vdbc/sequence/Progress.h>
#include <vdbc/sequence/Sequence.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <iostream>
#include <new>
#include <optional>
#include <unistd.h>
#if defined(VDBC_HAVE_MIMALLOC)
#include <mimalloc.h>
#include <cstdlib>
#elif defined(__GLIBC__)
#include <malloc.h>
#endif

namespace {

/// 1 (warning) and 2 (failure) are Report::exitCode, the gates' level
enum ExitCode { kOk = 0, kUsage = 3, kInput = 4, kOutput = 5, kInternal = 6 };

std::string commandLine(int argc, char** argv)
{
    std::string s;
    for (int i = 0; i < argc; ++i) s += (i ? " " : "") + std::string(argv[i]);
    return s;
}

#if defined(VDBC_HAVE_MIMALLOC)
/// Whether @a envp (the environment a .preinit_array function receives: getenv() is not yet
/// set up then) has the variable @a name
bool hasVariable(char** envp, const char* name)
{
    const size_t n = std::strlen(name);
    for (char** e = envp; e && *e; ++e) {
        if (std::strncmp(*e, name, n) == 0 && (*e)[n] == '=') return true;
    }
    return false;
}

/// mimalloc's setting for this tool (README, "Memory allocator"), unless the environment sets
/// it: its 32 MiB segments on transparent huge pages (large OS pages; the 2 MiB pages are
/// still allocated one at a time, as they are touched). A 4 KiB page touched for the first
/// time costs a fault and a zero-fill, about 15 us on the virtual machines of
/// docs/BENCHMARKS.md: loading a .vdb allocates a 2 KiB buffer per leaf, on every core, and
/// the metric grids as many again.
///
/// mimalloc reads its options once, when it starts, which is before main() (the first
/// malloc of a library's constructor): this runs from the executable's .preinit_array,
/// which the dynamic loader calls before the initialisers of every library.
void configureAllocator(int, char**, char** envp)
{
    if (!hasVariable(envp, "MIMALLOC_LARGE_OS_PAGES")) mi_option_set(mi_option_large_os_pages, 1);
}
__attribute__((section(".preinit_array"), used)) void (*const configureAllocatorEntry)(
    int, char**, char**) = &configureAllocator;
#endif

/// The allocator this process runs on, for --version: mimalloc only if its malloc is the one
/// that answers (a block from malloc lies in mimalloc's heap)
std::string allocatorText()
{
#if defined(VDBC_HAVE_MIMALLOC)
    void* p = std::malloc(64);
    const bool active = mi_is_in_heap_region(p);
    std::free(p);
    const int v = mi_version();
    std::string s = "mimalloc " + std::to_string(v / 100) + "." + std::to_string(v / 10 % 10) +
                    "." + std::to_string(v % 10);
    if (!active) return s + " linked, but glibc's malloc answers";
    return s + (mi_option_is_enabled(mi_option_large_os_pages) ? ", large OS pages" : "");
#else
    return "system malloc";
#endif
}

int fail(int code, const std::string& kind, const std::string& msg, int argc, char** argv)
{
    std::cerr << "vdb_compare: " << kind << msg << "\n  command: " << commandLine(argc, argv)
              << "\n";
    return code;
}

} // namespace

int main(int argc, char** argv)
{
#if !defined(VDBC_HAVE_MIMALLOC) && defined(__GLIBC__)
    // Keep freed memory for the next allocation instead of returning it to the kernel: the
    // stages allocate and free buffers of megabytes one after the other (the file's bytes, the
    // bricks, the image planes), and a page the kernel hands out anew costs a fault and a
    // zero-fill (about 15 us per 4 KiB page on the virtual machines of docs/BENCHMARKS.md).
    // 32 MiB is glibc's largest mmap threshold; larger blocks are still mapped and unmapped.
    mallopt(M_MMAP_THRESHOLD, 32 << 20);
    mallopt(M_TRIM_THRESHOLD, 1 << 30);
#endif
    try {
        vdbc::cli::ParsedCommand pc = vdbc::cli::parseCommandLine(argc, argv);
        switch (pc.command) {
        case vdbc::cli::Command::Help:
            if (pc.helpIsError) {
                std::cerr << vdbc::cli::usageText("") << "\nvdb_compare: usage error: no command given\n";
                return kUsage;
            }
            std::cout << vdbc::cli::usageText(pc.helpTopic);
            return kOk;
        case vdbc::cli::Command::Version:
            std::cout << "vdb_compare " << VDBC_VERSION << "\nallocator: " << allocatorText() << "\n";
            return kOk;
        case vdbc::cli::Command::List: std::cout << vdbc::cli::listText(); return kOk;
        default: break;
        }

        if (pc.command == vdbc::cli::Command::Bench) {
            if (!pc.quiet) pc.bench.log = [](const std::string& m) { std::cerr << m << "\n"; };
            const vdbc::BenchReport report = vdbc::runBench(pc.bench);
            if (!pc.quiet) std::cout << report.table;
            return kOk;
        }

        if (pc.command == vdbc::cli::Command::Diff && !pc.sequence) {
            if (!pc.quiet) pc.diff.log = [](const std::string& m) { std::cerr << m << "\n"; };
            const vdbc::DiffReport report = vdbc::runDiff(pc.diff);
            if (!pc.quiet) std::cout << report.table;
            return report.exitCode; // idiff's: 0 pass, 1 warning, 2 failure
        }

        if (pc.command == vdbc::cli::Command::Merge) {
            if (pc.mergeTiles) { // the whole run's outputs from its tiles (TileRun.h)
                const vdbc::Report report = vdbc::mergeTiles(pc.job, pc.mergeDirs);
                if (pc.json) std::cout << report.summaryJson;
                else if (!pc.quiet) std::cout << report.table << report.verdict << "\n";
                return report.exitCode;
            }
            const vdbc::SequenceReport report = vdbc::mergeSequenceFolders(pc.mergeDirs, pc.mergeOut, pc.plot);
            if (pc.json) std::cout << report.sequenceJson;
            else if (!pc.quiet) std::cout << report.table << report.verdict << "\n";
            return report.exitCode;
        }

        // Progress on stderr (--progress: a bar redrawn at most 4 times a second on a
        // terminal, or lines for farm logs; Progress.h)
        const bool tty = ::isatty(STDERR_FILENO) == 1;
        // (a single run off a terminal prints progress only when --progress asks for it)
        const vdbc::ProgressMode progress =
            pc.quiet || (!pc.sequence && !tty && pc.progress == "auto")
                ? vdbc::ProgressMode::None
                : vdbc::parseProgressMode(pc.progress, tty);
        const auto toStderr = [](const std::string& t) {
            std::fputs(t.c_str(), stderr);
            std::fflush(stderr);
        };
        if (pc.sequence) {
            pc.sequence->progress = progress;
            pc.sequence->progressOut = toStderr;
            if (!pc.quiet) pc.sequence->log = [](const std::string& m) { std::cerr << m << "\n"; };
            const vdbc::SequenceReport report = vdbc::runSequence(*pc.sequence);
            if (pc.json) {
                std::cout << report.sequenceJson;
            } else if (!pc.quiet) {
                std::cout << report.table << report.verdict << "\n";
            }
            return report.exitCode; // the worst frame's
        }
        std::optional<vdbc::ProgressMeter> meter;
        if (progress != vdbc::ProgressMode::None) {
            meter.emplace(progress, 1, toStderr);
            meter->beginFrame(0, -1);
            meter->startTicker(); // redraws while the outputs are written
            pc.job.render.progress = [&meter](size_t done, size_t total) { meter->renderProgress(done, total); };
            pc.job.stage = [&meter](const std::string& s) { meter->stage(s); };
        }
        if (!pc.quiet) {
            pc.job.log = [&meter](const std::string& m) {
                if (meter) meter->print(m); // (the bar's line cleared, then drawn again)
                else std::cerr << m << "\n";
            };
        }
        if (std::getenv("VDBC_TEST_INTERNAL_ERROR")) {
            throw std::logic_error("VDBC_TEST_INTERNAL_ERROR is set (a test hook)");
        }
        const vdbc::Report report = pc.command == vdbc::cli::Command::Probe
                                        ? vdbc::runProbe(pc.job, pc.probeX, pc.probeY)
                                        : vdbc::runJob(pc.job);
        if (meter) meter->finish();
        if (pc.json) {
            std::cout << report.summaryJson; // stdout holds the summary and nothing else
        } else if (!pc.quiet) {
            std::cout << report.table;
            if (!report.verdict.empty()) std::cout << report.verdict << "\n"; // idiff's last line
        }
        return report.exitCode; // 0 pass, 1 warning, 2 failure
    } catch (const vdbc::UsageError& e) {
        return fail(kUsage, "usage error: ", e.what(), argc, argv);
    } catch (const vdbc::InputError& e) {
        return fail(kInput, "input error: ", e.what(), argc, argv);
    } catch (const vdbc::OutputError& e) {
        return fail(kOutput, "output error: ", e.what(), argc, argv);
    } catch (const std::bad_alloc&) {
        // An allocation the estimates did not foresee (MemoryBudget.h): a message, not an abort
        return fail(kInternal, "out of memory: ",
                    "an allocation failed; lower the request (--res, the volumes) or its "
                    "--max-memory, or run with more memory",
                    argc, argv);
    } catch (const std::exception& e) {
        return fail(kInternal, "internal error: ", e.what(), argc, argv);
    }
}
