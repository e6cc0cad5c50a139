/// @file _vdbcompare.cpp
/// @brief The native part of the Python module vdbcompare (python/vdbcompare/__init__.py):
/// one call, run(argv), that parses a command line with the command-line tool's own option
/// layer (lib/vdbc/cli/Options.cpp, the tool's: the same options, defaults and validation), runs the
/// job with vdbc::runJob and returns the summary, the table and every channel.
///
/// vdbc's exceptions become Python exceptions with the same messages: vdbcompare.Error and
/// its subclasses UsageError (also a ValueError), InputError and OutputError (also OSError).

#include <vdbc/cli/Options.h>

#include <vdbc/core/Exceptions.h>
#include <vdbc/io/ExrIO.h>

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cstring>
#include <filesystem>
#include <string>
#include <vector>

namespace py = pybind11;

namespace {

py::dict channelsOf(const vdbc::Image& image)
{
    py::dict channels;
    for (const vdbc::Channel& c : image.channels) {
        py::array_t<float> a({py::ssize_t(image.height), py::ssize_t(image.width)});
        std::memcpy(a.mutable_data(), c.data.data(), c.data.size() * sizeof(float));
        channels[py::str(c.name)] = std::move(a);
    }
    return channels;
}

/// run(argv) -> {"summary": str, "table": str, "verdict": str, "exit_code": int,
///               "files": [str], "width": int, "height": int,
///               "channels": {name: float32 array of shape (height, width)}}
/// exit_code and verdict are the tool's (0 pass, 1 warning, 2 failure; its last stdout line).
py::dict run(const std::vector<std::string>& args)
{
    std::vector<const char*> argv;
    argv.reserve(args.size());
    for (const std::string& a : args) argv.push_back(a.c_str());
    vdbc::cli::ParsedCommand pc = vdbc::cli::parseCommandLine(int(argv.size()), argv.data());
    if (pc.command != vdbc::cli::Command::Compare && pc.command != vdbc::cli::Command::Render) {
        throw vdbc::UsageError("the module runs compare and render only");
    }
    pc.job.keepImage = true;
    vdbc::Report report;
    {
        py::gil_scoped_release release; // the job runs on TBB's workers
        report = vdbc::runJob(pc.job);
    }
    const vdbc::Image& image = report.image;
    py::dict out;
    out["summary"] = report.summaryJson;
    out["table"] = report.table;
    out["verdict"] = report.verdict;
    out["exit_code"] = report.exitCode;
    out["files"] = report.files;
    out["width"] = image.width;
    out["height"] = image.height;
    out["channels"] = channelsOf(image);
    return out;
}

} // namespace

PYBIND11_MODULE(_vdbcompare, m)
{
    m.doc() = "native part of vdbcompare: run(argv) with the vdb_compare tool's option layer";
    // Registered base first: pybind11 tries the most recently registered translator first
    static py::exception<vdbc::Error> error(m, "Error");
    static py::exception<vdbc::UsageError> usage(m, "UsageError",
                                                 py::make_tuple(error, py::handle(PyExc_ValueError)));
    static py::exception<vdbc::InputError> input(m, "InputError",
                                                 py::make_tuple(error, py::handle(PyExc_OSError)));
    static py::exception<vdbc::OutputError> output(m, "OutputError",
                                                   py::make_tuple(error, py::handle(PyExc_OSError)));
    py::register_exception_translator([](std::exception_ptr p) {
        try {
            if (p) std::rethrow_exception(p);
        } catch (const vdbc::UsageError& e) {
            usage(e.what());
        } catch (const vdbc::InputError& e) {
            input(e.what());
        } catch (const vdbc::OutputError& e) {
            output(e.what());
        } catch (const vdbc::Error& e) {
            error(e.what());
        }
    });
    m.def("run", &run, py::arg("argv"),
          "Parse argv as the vdb_compare command line (argv[0] is the program name), run the "
          "compare or render job and return its summary, table, files and channels");
    m.def("exr_channels", [](const std::string& path) { return channelsOf(vdbc::readExr(path)); },
          py::arg("path"),
          "Every channel of an EXR file (compare.exr, render.exr) as a float32 array of shape "
          "(height, width), by name");
    m.attr("version") = VDBC_VERSION;
}
