/// @file Text.h
/// @brief The text helpers every stage shares: quoting, trimming, splitting into words, joining,
/// shortest round-trip numbers, parsing whole numbers, and the closest valid name for "did you
/// mean" messages.
#pragma once

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cstdint>
#include <cstdlib>
#include <sstream>
#include <string>
#include <vector>

namespace vdbc {

/// @a s in single quotes, the way every message names files and values
inline std::string quote(const std::string& s) { return "'" + s + "'"; }

/// @a s without leading and trailing white space (space, tab, CR, LF, FF, VT)
inline std::string trim(const std::string& s)
{
    const char* ws = " \t\r\n\f\v";
    const size_t b = s.find_first_not_of(ws);
    if (b == std::string::npos) return std::string();
    return s.substr(b, s.find_last_not_of(ws) - b + 1);
}

/// @a s with ASCII letters in lower case
inline std::string toLower(std::string s)
{
    for (char& c : s) c = (c >= 'A' && c <= 'Z') ? char(c - 'A' + 'a') : c;
    return s;
}

/// The items of @a items with @a sep between them
template<class Range, class ToString>
std::string join(const Range& items, const std::string& sep, ToString toString)
{
    std::string out;
    bool first = true;
    for (const auto& item : items) {
        if (!first) out += sep;
        out += toString(item);
        first = false;
    }
    return out;
}

inline std::string join(const std::vector<std::string>& items, const std::string& sep)
{
    return join(items, sep, [](const std::string& s) { return s; });
}

/// The shortest decimal text that reads back as exactly @a x (0.99, not 0.98999999999999999);
/// "inf", "-inf" and "nan" for the non-finite values
inline std::string shortest(double x)
{
    char buf[32];
    const std::to_chars_result r = std::to_chars(buf, buf + sizeof buf, x);
    return std::string(buf, r.ptr);
}

/// Whether all of @a s is one finite number (std::from_chars' grammar: no leading space or '+',
/// no "inf" or "nan"), stored in @a x
inline bool parseFinite(const std::string& s, double& x)
{
    const char* end = s.data() + s.size();
    const std::from_chars_result r = std::from_chars(s.data(), end, x);
    return !s.empty() && r.ec == std::errc() && r.ptr == end && x - x == 0.0;
}

/// The whitespace-separated words of @a s
inline std::vector<std::string> words(const std::string& s)
{
    std::istringstream is(s);
    std::vector<std::string> out;
    for (std::string w; is >> w;) out.push_back(w);
    return out;
}

/// Whether all of @a s is one decimal integer that fits in 64 bits (std::strtoll's grammar),
/// stored in @a out
inline bool parseInt(const std::string& s, int64_t& out)
{
    if (s.empty()) return false;
    errno = 0;
    char* end = nullptr;
    const long long v = std::strtoll(s.c_str(), &end, 10);
    if (errno != 0 || end != s.c_str() + s.size()) return false;
    out = v;
    return true;
}

/// Whether all of @a s is one floating-point number in range (std::strtod's grammar: "nan"
/// and "inf" included), stored in @a out
inline bool parseDouble(const std::string& s, double& out)
{
    if (s.empty()) return false;
    errno = 0;
    char* end = nullptr;
    const double v = std::strtod(s.c_str(), &end);
    if (errno == ERANGE || end != s.c_str() + s.size()) return false;
    out = v;
    return true;
}

/// Levenshtein distance of @a a and @a b (insertions, deletions, substitutions; each costs 1)
inline size_t editDistance(const std::string& a, const std::string& b)
{
    std::vector<size_t> row(b.size() + 1);
    for (size_t j = 0; j <= b.size(); ++j) row[j] = j;
    for (size_t i = 1; i <= a.size(); ++i) {
        size_t diag = row[0];
        row[0] = i;
        for (size_t j = 1; j <= b.size(); ++j) {
            const size_t up = row[j];
            row[j] = std::min({row[j] + 1, row[j - 1] + 1, diag + (a[i - 1] == b[j - 1] ? 0 : 1)});
            diag = up;
        }
    }
    return row[b.size()];
}

/// The candidate closest to @a name (by editDistance; a candidate that starts with @a name
/// counts as distance 1), or "" when none is within a third of the longer name's length
/// (at least 2 edits): too far to be a typing slip
inline std::string closestName(const std::string& name, const std::vector<std::string>& candidates)
{
    std::string best;
    size_t bestDistance = std::string::npos;
    for (const std::string& c : candidates) {
        size_t d = editDistance(name, c);
        if (!name.empty() && c.compare(0, name.size(), name) == 0) d = std::min<size_t>(d, 1);
        const size_t limit = std::max<size_t>(2, std::max(name.size(), c.size()) / 3);
        if (d <= limit && d < bestDistance) {
            best = c;
            bestDistance = d;
        }
    }
    return best;
}

/// " (did you mean 'X'?)" for the closest candidate, or "" when none is close
inline std::string didYouMean(const std::string& name, const std::vector<std::string>& candidates,
                              const std::string& prefix = "")
{
    const std::string c = closestName(name, candidates);
    return c.empty() ? std::string() : " (did you mean '" + prefix + c + "'?)";
}

} // namespace vdbc
