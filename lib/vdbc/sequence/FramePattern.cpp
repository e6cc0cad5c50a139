#include "vdbc/sequence/FramePattern.h"

#include "vdbc/core/Exceptions.h"

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cstdlib>
#include <filesystem>
#include <set>

namespace vdbc {

namespace fs = std::filesystem;

namespace {

/// One frame token found in a file name: where it starts, its length and padding
struct Token
{
    size_t pos = 0, len = 0;
    int padding = 0;
};

/// Every frame token of @a name, left to right
std::vector<Token> findTokens(const std::string& name)
{
    std::vector<Token> tokens;
    for (size_t i = 0; i < name.size();) {
        if (name[i] == '#') {
            size_t j = i;
            while (j < name.size() && name[j] == '#') ++j;
            tokens.push_back({i, j - i, int(j - i)});
            i = j;
        } else if (name[i] == '%') {
            // %d or %0Nd
            size_t j = i + 1;
            int pad = 0;
            if (j < name.size() && name[j] == '0') {
                ++j;
                size_t k = j;
                while (k < name.size() && std::isdigit(static_cast<unsigned char>(name[k]))) ++k;
                if (k == j || k - j > 2) { ++i; continue; }
                pad = std::atoi(name.substr(j, k - j).c_str());
                j = k;
            }
            if (j < name.size() && name[j] == 'd') {
                tokens.push_back({i, j + 1 - i, pad});
                i = j + 1;
            } else {
                ++i;
            }
        } else if (name[i] == '$' && i + 1 < name.size() && name[i + 1] == 'F') {
            size_t j = i + 2;
            while (j < name.size() && j < i + 4 && std::isdigit(static_cast<unsigned char>(name[j]))) ++j;
            const int pad = j > i + 2 ? std::atoi(name.substr(i + 2, j - i - 2).c_str()) : 0;
            tokens.push_back({i, j - i, pad});
            i = j;
        } else {
            ++i;
        }
    }
    return tokens;
}

std::string padded(int frame, int padding)
{
    std::string digits = std::to_string(frame);
    if (int(digits.size()) < padding) digits.insert(0, size_t(padding) - digits.size(), '0');
    return digits;
}

/// A whole number >= 0 of at most 9 digits, or -1
int parseFrame(const std::string& s)
{
    if (s.empty() || s.size() > 9) return -1;
    for (char c : s) {
        if (!std::isdigit(static_cast<unsigned char>(c))) return -1;
    }
    return std::atoi(s.c_str());
}

} // namespace

std::string FramePattern::path(int frame) const
{
    return folder + prefix + padded(frame, padding) + suffix;
}

std::vector<int> FramePattern::framesOnDisk() const
{
    std::vector<int> frames;
    std::error_code ec;
    const fs::path dir = folder.empty() ? fs::path(".") : fs::path(folder);
    for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
        const std::string name = it->path().filename().string();
        if (name.size() <= prefix.size() + suffix.size() || name.compare(0, prefix.size(), prefix) != 0 ||
            name.compare(name.size() - suffix.size(), suffix.size(), suffix) != 0) {
            continue;
        }
        const std::string digits = name.substr(prefix.size(), name.size() - prefix.size() - suffix.size());
        const int f = parseFrame(digits);
        if (f >= 0 && padded(f, padding) == digits) frames.push_back(f);
    }
    std::sort(frames.begin(), frames.end());
    return frames;
}

std::optional<FramePattern> parseFramePattern(const std::string& path)
{
    const size_t slash = path.find_last_of('/');
    const std::string folder = slash == std::string::npos ? "" : path.substr(0, slash + 1);
    const std::string name = slash == std::string::npos ? path : path.substr(slash + 1);
    const std::vector<Token> tokens = findTokens(name);
    if (tokens.empty()) return std::nullopt;
    if (tokens.size() > 1) {
        throw UsageError("'" + path + "' holds " + std::to_string(tokens.size()) +
                         " frame tokens; a sequence pattern has one: ####, %04d or $F4");
    }
    FramePattern p;
    p.text = path;
    p.folder = folder;
    p.prefix = name.substr(0, tokens[0].pos);
    p.suffix = name.substr(tokens[0].pos + tokens[0].len);
    p.padding = tokens[0].padding;
    return p;
}

std::vector<int> parseFrameList(const std::string& text, const std::string& option)
{
    const std::string grammar = "; frames are A, A-B or A-BxSTEP items separated by commas "
                                "(whole numbers >= 0, A <= B, STEP >= 1), e.g. 1001-1240 or 1-99x2";
    std::set<int> frames;
    size_t start = 0;
    while (start <= text.size()) {
        const size_t comma = text.find(',', start);
        const std::string item = text.substr(start, comma == std::string::npos ? std::string::npos : comma - start);
        const auto bad = [&](const std::string& why) {
            return UsageError("--" + option + " '" + text + "': '" + item + "' " + why + grammar);
        };
        std::string range = item, stepText;
        const size_t x = item.find('x');
        if (x != std::string::npos) {
            range = item.substr(0, x);
            stepText = item.substr(x + 1);
        }
        const size_t dash = range.find('-');
        const int a = parseFrame(dash == std::string::npos ? range : range.substr(0, dash));
        const int b = dash == std::string::npos ? a : parseFrame(range.substr(dash + 1));
        const int step = x == std::string::npos ? 1 : parseFrame(stepText);
        if (a < 0 || b < 0 || step < 0) throw bad("is not a frame range");
        if (b < a) throw bad("ends before it starts");
        if (step < 1) throw bad("has a step below 1");
        if (uint64_t((int64_t(b) - a) / step) + frames.size() > 1000000u) throw bad("names more than a million frames");
        for (int64_t f = a; f <= b; f += step) frames.insert(int(f));
        if (comma == std::string::npos) break;
        start = comma + 1;
    }
    return {frames.begin(), frames.end()};
}

std::string frameListText(const std::vector<int>& frames)
{
    std::string s;
    for (size_t i = 0; i < frames.size();) {
        size_t j = i;
        while (j + 1 < frames.size() && frames[j + 1] == frames[j] + 1) ++j;
        s += (s.empty() ? "" : ",") + std::to_string(frames[i]);
        if (j > i) s += "-" + std::to_string(frames[j]);
        i = j + 1;
    }
    return s;
}

} // namespace vdbc
