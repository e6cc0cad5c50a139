/// @file Progress.h
/// @brief Progress over the frames of a sequence (or the tiles of one render), with an ETA.
///
/// Two forms: Bar (a terminal): one line redrawn in place ("\r"), at most once per
/// kRedrawSeconds, and always at the start and end of each frame; Lines (farm logs): one line
/// per finished frame, and one per 10 % of a frame's render. The ETA is the elapsed time times
/// (1 - done) / done, done the fraction of the whole work (finished frames, plus the render
/// fraction of the current frame) once it exceeds 0; "--" before.
#pragma once

#include <chrono>
#include <functional>
#include <string>

namespace vdbc {

enum class ProgressMode { None, Bar, Lines };

/// Parse --progress: auto (Bar when @a terminal, else Lines), bar, lines, none.
/// @throw UsageError naming the value and the choices.
ProgressMode parseProgressMode(const std::string& text, bool terminal);

class ProgressMeter
{
public:
    using Clock = std::chrono::steady_clock;
    static constexpr double kRedrawSeconds = 0.25;

    /// @a out receives the text to print as is (Bar: "\r..." redraws; Lines: whole lines with
    /// "\n"); @a now the clock (tests pass their own).
    ProgressMeter(ProgressMode mode, int frames, std::function<void(const std::string&)> out,
                  std::function<Clock::time_point()> now = &Clock::now);

    /// Frame number @a frame (the @a index-th of the frames, from 0) starts; frame -1: a single
    /// run (the bar says "rendering", Lines prints only the render's 10 % steps)
    void beginFrame(int index, int frame);
    /// The current frame's render is @a done of @a total tiles (from the renderer's callback)
    void renderProgress(size_t done, size_t total);
    /// What the current frame is doing (a log line), shown on the bar
    void note(const std::string& text);
    /// The current frame is finished (@a status: "PASS", "resumed", ...)
    void endFrame(const std::string& status);
    /// The last line: a newline after the bar
    void finish();

    /// How many times the bar was drawn or a line written (tests)
    int draws() const { return mDraws; }

private:
    void draw(bool force);
    std::string etaText(double done) const;

    ProgressMode mMode;
    int mFrames;
    std::function<void(const std::string&)> mOut;
    std::function<Clock::time_point()> mNow;
    Clock::time_point mStart, mLastDraw;
    bool mDrawn = false;
    int mIndex = 0, mFrame = 0, mLastDecile = -1;
    double mFraction = 0.0;
    std::string mNote;
    int mDraws = 0;
};

} // namespace vdbc
