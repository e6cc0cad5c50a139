#include "vdbc/sequence/Progress.h"

#include "vdbc/core/Exceptions.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace vdbc {

namespace {
double seconds(ProgressMeter::Clock::duration d)
{
    return std::chrono::duration<double>(d).count();
}
} // namespace

ProgressMode parseProgressMode(const std::string& text, bool terminal)
{
    if (text == "auto") return terminal ? ProgressMode::Bar : ProgressMode::Lines;
    if (text == "bar") return ProgressMode::Bar;
    if (text == "lines") return ProgressMode::Lines;
    if (text == "none") return ProgressMode::None;
    throw UsageError("--progress '" + text + "' is invalid; valid choices: auto, bar, lines, none");
}

ProgressMeter::ProgressMeter(ProgressMode mode, int frames, std::function<void(const std::string&)> out,
                             std::function<Clock::time_point()> now)
    : mMode(mode), mFrames(std::max(frames, 1)), mOut(std::move(out)), mNow(std::move(now))
{
    mStart = mLastDraw = mFrameStart = mRenderEnd = mNow();
}

ProgressMeter::~ProgressMeter()
{
    stopTicker();
}

void ProgressMeter::startTicker()
{
    if (mMode != ProgressMode::Bar || mTicker.joinable()) return;
    mTicker = std::thread([this] {
        std::unique_lock<std::mutex> lock(mMutex);
        while (!mWake.wait_for(lock, std::chrono::duration<double>(kRedrawSeconds), [this] { return mStop; })) {
            if (mBegun) draw(false);
        }
    });
}

void ProgressMeter::stopTicker()
{
    {
        std::lock_guard<std::mutex> lock(mMutex);
        mStop = true;
    }
    mWake.notify_all();
    if (mTicker.joinable()) mTicker.join();
}

void ProgressMeter::tick()
{
    std::lock_guard<std::mutex> lock(mMutex);
    if (mBegun) draw(false);
}

int ProgressMeter::draws() const
{
    std::lock_guard<std::mutex> lock(mMutex);
    return mDraws;
}

double ProgressMeter::doneLocked() const
{
    return (double(mIndex) + mFramePart) / double(mFrames);
}

std::string ProgressMeter::etaText(double done) const
{
    const double elapsed = seconds(mNow() - mStart);
    if (!(done > 0.0)) return "ETA --";
    const double left = elapsed * (1.0 - done) / done;
    char buf[48];
    if (left >= 3600.0) {
        std::snprintf(buf, sizeof buf, "ETA %dh%02dm", int(left / 3600.0), int(std::fmod(left, 3600.0) / 60.0));
    } else if (left >= 60.0) {
        std::snprintf(buf, sizeof buf, "ETA %dm%02ds", int(left / 60.0), int(std::fmod(left, 60.0)));
    } else {
        std::snprintf(buf, sizeof buf, "ETA %ds", int(std::ceil(left)));
    }
    return buf;
}

std::string ProgressMeter::countText(double done) const
{
    char buf[48];
    if (mFrame < 0) {
        std::snprintf(buf, sizeof buf, "%d%%, ", int(100.0 * done));
    } else {
        std::snprintf(buf, sizeof buf, "%d/%d, %d%%, ", mIndex + 1, mFrames, int(100.0 * done));
    }
    return buf + etaText(done);
}

void ProgressMeter::draw(bool force)
{
    if (mMode != ProgressMode::Bar) return;
    const Clock::time_point t = mNow();
    if (!force && mDrawn && seconds(t - mLastDraw) < kRedrawSeconds) return;
    mLastDraw = t;
    mDrawn = true;
    const double done = doneLocked();
    char head[96];
    if (mFrame < 0) { // one run, not a sequence
        std::snprintf(head, sizeof head, "%3d%% %s", int(100.0 * done), etaText(done).c_str());
    } else {
        std::snprintf(head, sizeof head, "frame %d/%d (%d) %3d%% %s", mIndex + 1, mFrames, mFrame,
                      int(100.0 * done), etaText(done).c_str());
    }
    std::string line = head;
    if (!mNote.empty()) line += "  " + mNote;
    if (line.size() > 110) line = line.substr(0, 107) + "...";
    line.resize(110, ' '); // over the previous, longer text
    mOut("\r" + line);
    ++mDraws;
}

void ProgressMeter::beginFrame(int index, int frame)
{
    std::lock_guard<std::mutex> lock(mMutex);
    mBegun = true;
    mIndex = index;
    mFrame = frame;
    mFrameStart = mNow();
    mRendered = false;
    mRenderFraction = mFramePart = 0.0;
    mLastDecile = -1;
    mNote.clear();
    draw(true);
}

void ProgressMeter::renderProgress(size_t done, size_t total)
{
    if (total == 0) return;
    std::lock_guard<std::mutex> lock(mMutex);
    mRenderFraction = std::min(1.0, double(done) / double(total));
    const double share = mFrameSeconds > 0.0 ? mRenderSeconds / mFrameSeconds : kDefaultRenderShare;
    mFramePart = share * mRenderFraction;
    if (done >= total && !mRendered) {
        mRendered = true;
        mRenderEnd = mNow();
    }
    if (mMode == ProgressMode::Lines) {
        const int decile = int(std::floor(mRenderFraction * 10.0 + 1e-9));
        if (decile > mLastDecile && decile > 0) {
            mLastDecile = decile;
            mOut((mFrame < 0 ? std::string() : "frame " + std::to_string(mFrame) + ": ") + "rendering " +
                 std::to_string(decile * 10) + "%\n");
            ++mDraws;
        }
        return;
    }
    mNote = "rendering";
    draw(false);
}

void ProgressMeter::note(const std::string& text)
{
    std::lock_guard<std::mutex> lock(mMutex);
    mNote = text;
    draw(false);
}

void ProgressMeter::stage(const std::string& text)
{
    std::lock_guard<std::mutex> lock(mMutex);
    mNote = text;
    if (mMode == ProgressMode::Lines) {
        mOut((mFrame < 0 ? std::string() : "frame " + std::to_string(mFrame) + ": ") + text + " (" +
             countText(doneLocked()) + ")\n");
        ++mDraws;
        return;
    }
    draw(false);
}

void ProgressMeter::print(const std::string& text)
{
    std::lock_guard<std::mutex> lock(mMutex);
    if (mMode == ProgressMode::Bar && mDrawn) {
        mOut("\r\033[K" + text + "\n"); // the bar's line, cleared; drawn again at the next call
        mDrawn = false;
    } else {
        mOut(text + "\n");
    }
}

void ProgressMeter::endFrame(const std::string& status)
{
    std::lock_guard<std::mutex> lock(mMutex);
    if (mRendered) {
        const Clock::time_point t = mNow();
        mRenderSeconds += seconds(mRenderEnd - mFrameStart);
        mFrameSeconds += seconds(t - mFrameStart);
    }
    mFramePart = 1.0;
    if (mMode == ProgressMode::Lines && mFrame >= 0) {
        mOut("frame " + std::to_string(mFrame) + " " + status + " (" + countText(doneLocked()) + ")\n");
        ++mDraws;
        return;
    }
    mNote = status;
    draw(true);
}

void ProgressMeter::finish()
{
    stopTicker();
    std::lock_guard<std::mutex> lock(mMutex);
    if (mMode == ProgressMode::Bar && mDrawn) mOut("\n");
}

} // namespace vdbc
