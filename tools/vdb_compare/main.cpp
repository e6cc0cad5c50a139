/// @file main.cpp
/// @brief The vdb_compare command: options -> vdbc::runJob -> files, table and exit code.
///
/// The only place where exceptions become messages and exit codes:
/// 0 success, 1 differences over --fail-above, 2 usage or input error, 3 output error,
/// 4 internal error.

#include "Options.h"

#include <vdbc/Exceptions.h>

#include <OpenEXR/ImfThreading.h>

#include <chrono>
#include <cstdio>
#include <algorithm>
#include <iostream>
#include <thread>
#include <unistd.h>
#if defined(__GLIBC__)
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

int fail(int code, const std::string& kind, const std::string& msg, int argc, char** argv)
{
    std::cerr << "vdb_compare: " << kind << msg << "\n  command: " << commandLine(argc, argv)
              << "\n";
    return code;
}

} // namespace

int main(int argc, char** argv)
{
#if defined(__GLIBC__)
    // Keep freed memory for the next allocation instead of returning it to the kernel: the
    // stages allocate and free buffers of megabytes one after the other (the file's bytes, the
    // bricks, the image planes), and a page the kernel hands out anew costs a fault and a
    // zero-fill (about 15 us per 4 KiB page on the virtual machines of docs/BENCHMARKS.md).
    // 32 MiB is glibc's largest mmap threshold; larger blocks are still mapped and unmapped.
    mallopt(M_MMAP_THRESHOLD, 32 << 20);
    mallopt(M_TRIM_THRESHOLD, 1 << 30);
#endif
    try {
        vdbc_cli::ParsedCommand pc = vdbc_cli::parseCommandLine(argc, argv);
        switch (pc.command) {
        case vdbc_cli::Command::Help: std::cout << vdbc_cli::usageText(pc.helpTopic); return kOk;
        case vdbc_cli::Command::Version: std::cout << "vdb_compare " << VDBC_VERSION << "\n"; return kOk;
        case vdbc_cli::Command::List: std::cout << vdbc_cli::listText(); return kOk;
        default: break;
        }

        if (pc.command == vdbc_cli::Command::Bench) {
            if (!pc.quiet) pc.bench.log = [](const std::string& m) { std::cerr << m << "\n"; };
            const vdbc::BenchReport report = vdbc::runBench(pc.bench);
            if (!pc.quiet) std::cout << report.table;
            return kOk;
        }

        // OpenEXR's worker pool (compression of the EXR's line blocks): the --threads count
        {
            const int n = pc.job.render.threads > 0 ? pc.job.render.threads
                                                    : int(std::thread::hardware_concurrency());
            Imf::setGlobalThreadCount(std::max(n, 1));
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
