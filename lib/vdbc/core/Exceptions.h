/// @file Exceptions.h
/// @brief Typed exceptions thrown by the vdbc library.
///
/// The library never prints or exits. It throws one of these with a message meant for a user:
/// it names the file, the option or the value at fault and, where there is a closed set of
/// valid choices, lists them. Only the command-line tool turns them into text and exit codes
/// (see README "Exit codes"): UsageError and InputError -> 2, OutputError -> 3, anything else
/// -> 4 (internal error).
#pragma once

#include <stdexcept>
#include <string>

namespace vdbc {

/// Base class of every exception vdbc throws on purpose.
class Error : public std::runtime_error
{
public:
    explicit Error(const std::string& msg) : std::runtime_error(msg) {}
};

/// An option, a spec string or a combination of settings is invalid.
class UsageError : public Error
{
public:
    explicit UsageError(const std::string& msg) : Error(msg) {}
};

/// An input file is missing, unreadable, malformed or holds data vdbc refuses.
class InputError : public Error
{
public:
    explicit InputError(const std::string& msg) : Error(msg) {}
};

/// An output could not be written (folder missing or unwritable, disk full, ...).
class OutputError : public Error
{
public:
    explicit OutputError(const std::string& msg) : Error(msg) {}
};

} // namespace vdbc
