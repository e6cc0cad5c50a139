/// @file FramePattern.h
/// @brief Frame-numbered file names and frame ranges.
///
/// A pattern is a path whose file name holds exactly one frame token:
///   `#...#`  (N hashes: the frame padded with zeros to N digits, Nuke's and RV's form),
///   `%0Nd`, `%d` (printf's),
///   `$FN`, `$F` (Houdini's: padded to N digits; `$F` unpadded).
/// A frame wider than the padding is written in full (frame 12345 of `####` is "12345").
/// Frames are whole numbers >= 0.
#pragma once

#include <optional>
#include <string>
#include <vector>

namespace vdbc {

struct FramePattern
{
    std::string text;    ///< the pattern as given
    std::string folder;  ///< the part before the file name ("" or ending in '/')
    std::string prefix;  ///< the file name before the token
    std::string suffix;  ///< the file name after the token
    int padding = 0;     ///< minimum digits (0 or 1: unpadded)

    /// The path of @a frame (>= 0).
    std::string path(int frame) const;
    /// Every frame whose file exists in the pattern's folder, ascending: the names that read
    /// back exactly (prefix, the frame as path() writes it, suffix).
    std::vector<int> framesOnDisk() const;
};

/// The pattern of @a path, or nullopt when its file name holds no frame token.
/// @throw UsageError when the file name holds more than one token (naming it).
std::optional<FramePattern> parseFramePattern(const std::string& path);

/// Parse a frame list: comma-separated items `A`, `A-B` or `A-BxSTEP` (A <= B, STEP >= 1:
/// A, A+STEP, ... up to B), e.g. `1001-1240`, `1-99x2,100`. @return the frames, ascending,
/// each once. @throw UsageError naming @a option and the item, with the grammar.
std::vector<int> parseFrameList(const std::string& text, const std::string& option = "frames");

/// "1001-1003,1007" for a sorted list of frames (runs of consecutive frames joined).
std::string frameListText(const std::vector<int>& frames);

} // namespace vdbc
