/// @file ArgList.h
/// @brief The command-line list parser the bench helpers share ("256,256,256", "512x512").
#pragma once

#include <vdbc/core/Exceptions.h>

#include <array>
#include <cstddef>
#include <cstdlib>
#include <iostream>
#include <sstream>
#include <string>

namespace vdbc_bench {

/// Exactly N values of type T separated by @a sep. @throw vdbc::UsageError naming @a what.
template<class T, size_t N>
std::array<T, N> parseList(const std::string& s, const char* what, char sep = ',')
{
    std::array<T, N> out{};
    std::stringstream in(s);
    std::string tok;
    size_t i = 0;
    while (std::getline(in, tok, sep)) {
        if (i >= N) break;
        std::stringstream v(tok);
        v >> out[i];
        if (v.fail()) throw vdbc::UsageError(std::string("bad ") + what + " '" + s + "'");
        ++i;
    }
    if (i != N) throw vdbc::UsageError(std::string("bad ") + what + " '" + s + "'");
    return out;
}

/// The value after option argv[i] (@a i moves onto it); a missing value ends the program with
/// exit code 2 and a message naming @a tool and the option
inline std::string nextArg(int argc, char** argv, int& i, const char* tool)
{
    if (i + 1 >= argc) {
        std::cerr << tool << ": " << argv[i] << " needs a value\n";
        std::exit(2);
    }
    return argv[++i];
}

} // namespace vdbc_bench
