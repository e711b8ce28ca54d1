#pragma once
// Collects what is logged through spdlog's default logger (loader warnings, the validation layer) while in scope.
#include <spdlog/sinks/ringbuffer_sink.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <memory>
#include <string>

namespace vox::test
{

class LogCapture
{
public:
    LogCapture() : mSink(std::make_shared<spdlog::sinks::ringbuffer_sink_mt>(256))
    {
        spdlog::default_logger()->sinks().push_back(mSink);
    }
    ~LogCapture()
    {
        auto& sinks = spdlog::default_logger()->sinks();
        sinks.erase(std::remove(sinks.begin(), sinks.end(), mSink), sinks.end());
    }
    LogCapture(const LogCapture&) = delete;
    LogCapture& operator=(const LogCapture&) = delete;
    // Every line logged so far, formatted, concatenated.
    std::string text() const
    {
        std::string out;
        for (const std::string& line : mSink->last_formatted())
            out += line;
        return out;
    }

private:
    std::shared_ptr<spdlog::sinks::ringbuffer_sink_mt> mSink;
};

} // namespace vox::test
