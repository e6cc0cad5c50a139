/// @file Progress.h
/// @brief Progress over the frames of a sequence (or one run), with an ETA.
///
/// Two forms: Bar (a terminal): one line redrawn in place ("\r"), at most once per
/// kRedrawSeconds, and always at the start and end of each frame; a ticker (startTicker) redraws
/// it every kRedrawSeconds while a stage is silent (writing the outputs), so the stage and the
/// ETA stay current. Lines (farm logs): one line per finished frame, one per 10 % of a frame's
/// render and one per stage after it ("frame 12: writing compare.exr (12/100, 11%, ETA 3m10s)").
///
/// The ETA is the elapsed time times (1 - done) / done, done the fraction of the whole work
/// (finished frames, plus the current frame's part), once it exceeds 0; "--" before. A frame's
/// part: its render's fraction times the render's share of a frame, then that share once the
/// render is done (the stages after it: statistics, writing). The share is the time from the
/// frames' starts to their renders' ends over their whole time, summed over the finished frames
/// that rendered (kDefaultRenderShare before the first).
///
/// Every method may be called from any thread (one mutex; the output function runs under it).
#pragma once

#include <chrono>
#include <condition_variable>
#include <functional>
#include <mutex>
#include <string>
#include <thread>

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
    static constexpr double kDefaultRenderShare = 0.5;

    /// @a out receives the text to print as is (Bar: "\r..." redraws; Lines: whole lines with
    /// "\n"); @a now the clock (tests pass their own).
    ProgressMeter(ProgressMode mode, int frames, std::function<void(const std::string&)> out,
                  std::function<Clock::time_point()> now = &Clock::now);
    /// Stops the ticker
    ~ProgressMeter();
    ProgressMeter(const ProgressMeter&) = delete;
    ProgressMeter& operator=(const ProgressMeter&) = delete;

    /// Bar: a thread that calls tick() every kRedrawSeconds until finish() or destruction
    /// (nothing in the other modes)
    void startTicker();
    /// Bar: redraw if kRedrawSeconds passed since the last draw (the ticker's call)
    void tick();

    /// Frame number @a frame (the @a index-th of the frames, from 0) starts; frame -1: a single
    /// run (the bar shows no frame; Lines prints only the render's 10 % steps and the stages)
    void beginFrame(int index, int frame);
    /// The current frame's render is @a done of @a total tiles (from the renderer's callback)
    void renderProgress(size_t done, size_t total);
    /// What the current frame is doing (a log line), shown on the bar
    void note(const std::string& text);
    /// The current frame enters a stage after its render (Job::stage: "writing compare.exr"):
    /// on the bar, and a line in Lines mode
    void stage(const std::string& text);
    /// A log line of its own: Bar clears its line, prints @a text and a newline, and draws
    /// itself again below; otherwise @a text and a newline
    void print(const std::string& text);
    /// The current frame is finished (@a status: "PASS", "resumed", ...)
    void endFrame(const std::string& status);
    /// The last line: a newline after the bar; stops the ticker
    void finish();

    /// How many times the bar was drawn or a line written (tests)
    int draws() const;

private:
    void draw(bool force);
    double doneLocked() const;
    std::string etaText(double done) const;
    std::string countText(double done) const;
    void stopTicker();

    ProgressMode mMode;
    int mFrames;
    std::function<void(const std::string&)> mOut;
    std::function<Clock::time_point()> mNow;
    Clock::time_point mStart, mLastDraw, mFrameStart, mRenderEnd;
    bool mBegun = false, mDrawn = false, mRendered = false;
    int mIndex = 0, mFrame = 0, mLastDecile = -1;
    double mRenderFraction = 0.0, mFramePart = 0.0;
    double mRenderSeconds = 0.0, mFrameSeconds = 0.0; ///< over the finished frames that rendered
    std::string mNote;
    int mDraws = 0;

    mutable std::mutex mMutex;
    std::condition_variable mWake;
    bool mStop = false;
    std::thread mTicker;
};

} // namespace vdbc
