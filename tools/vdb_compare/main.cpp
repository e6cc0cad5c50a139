/// @file main.cpp
/// @brief The vdb_compare command: options -> vdbc::runJob -> files, table and exit code.
///
/// The only place where exceptions become messages and exit codes:
/// 0 success, 1 differences over --fail-above, 2 usage or input error, 3 output error,
/// 4 internal error.

#include <vdbc/cli/Options.h>
#include <vdbc/core/Exceptions.h>

#include <chrono>
#include <cstdio>
#include <cstring>
#include <iostream>
#include <unistd.h>
#if defined(VDBC_HAVE_MIMALLOC)
#include <mimalloc.h>
#include <cstdlib>
#elif defined(__GLIBC__)
#include <malloc.h>
#endif

namespace {

enum ExitCode { kOk = 0, kDifferences = 1, kUsageOrInput = 2, kOutput = 3, kInternal = 4 };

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
                return kUsageOrInput;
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

        // Progress on stderr for long work, when stderr is a terminal
        const bool tty = ::isatty(STDERR_FILENO) == 1;
        if (!pc.quiet) {
            pc.job.log = [](const std::string& m) { std::cerr << m << "\n"; };
        }
        if (!pc.quiet && tty) {
            auto start = std::chrono::steady_clock::now();
            pc.job.render.progress = [start](size_t done, size_t total) {
                const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() -
                                                               start).count();
                if (s > 1.0 || done == total) {
                    std::fprintf(stderr, "\rrendering %3d%%", int(100.0 * double(done) / double(total)));
                    if (done == total) std::fprintf(stderr, "\n");
                }
            };
        }
        const vdbc::Report report = vdbc::runJob(pc.job);
        if (!pc.quiet) std::cout << report.table;
        return report.exitCode == 1 ? kDifferences : kOk;
    } catch (const vdbc::UsageError& e) {
        return fail(kUsageOrInput, "usage error: ", e.what(), argc, argv);
    } catch (const vdbc::InputError& e) {
        return fail(kUsageOrInput, "input error: ", e.what(), argc, argv);
    } catch (const vdbc::OutputError& e) {
        return fail(kOutput, "output error: ", e.what(), argc, argv);
    } catch (const std::exception& e) {
        return fail(kInternal, "internal error: ", e.what(), argc, argv);
    }
}
