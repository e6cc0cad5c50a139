#include "vdbc/sequence/Progress.h"

#include "vdbc/core/Exceptions.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace vdbc {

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
    mStart = mLastDraw = mNow();
}

std::string ProgressMeter::etaText(double done) const
{
    const double elapsed = std::chrono::duration<double>(mNow() - mStart).count();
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

void ProgressMeter::draw(bool force)
{
    if (mMode != ProgressMode::Bar) return;
    const Clock::time_point t = mNow();
    if (!force && mDrawn && std::chrono::duration<double>(t - mLastDraw).count() < kRedrawSeconds) return;
    mLastDraw = t;
    mDrawn = true;
    const double done = (double(mIndex) + mFraction) / double(mFrames);
    char head[96];
    if (mFrame < 0) { // one run, not a sequence
        std::snprintf(head, sizeof head, "rendering %3d%% %s", int(100.0 * done), etaText(done).c_str());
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
    mIndex = index;
    mFrame = frame;
    mFraction = 0.0;
    mLastDecile = -1;
    mNote.clear();
    draw(true);
}

void ProgressMeter::renderProgress(size_t done, size_t total)
{
    if (total == 0) return;
    mFraction = std::min(1.0, double(done) / double(total));
    if (mMode == ProgressMode::Lines) {
        const int decile = int(std::floor(mFraction * 10.0 + 1e-9));
        if (decile > mLastDecile && decile > 0) {
            mLastDecile = decile;
            mOut((mFrame < 0 ? std::string() : "frame " + std::to_string(mFrame) + ": ") + "rendering " +
                 std::to_string(decile * 10) + "%\n");
            ++mDraws;
        }
        return;
    }
    draw(false);
}

void ProgressMeter::note(const std::string& text)
{
    mNote = text;
    draw(false);
}

void ProgressMeter::endFrame(const std::string& status)
{
    mFraction = 1.0;
    if (mMode == ProgressMode::Lines && mFrame >= 0) {
        const double done = double(mIndex + 1) / double(mFrames);
        char buf[64];
        std::snprintf(buf, sizeof buf, " (%d/%d, %d%%, ", mIndex + 1, mFrames, int(100.0 * done));
        mOut("frame " + std::to_string(mFrame) + " " + status + buf + etaText(done) + ")\n");
        ++mDraws;
        return;
    }
    mNote = status;
    draw(true);
}

void ProgressMeter::finish()
{
    if (mMode == ProgressMode::Bar && mDrawn) mOut("\n");
}

} // namespace vdbc
