#include "core/cancel.h"

#include <atomic>
#include <string>

namespace vox
{

namespace
{
// Lock-free atomics are async-signal-safe; the static_asserts make sure these are.
std::atomic<int> gScopes{0};
std::atomic<int> gSignal{0};
static_assert(std::atomic<int>::is_always_lock_free);
} // namespace

CancelledError::CancelledError(int sig)
    : Error(ExitCode::Cancelled, "interrupted by signal " + std::to_string(sig) + "; nothing was written"),
      signal(sig)
{
}

CancelScope::CancelScope()
{
    ++gScopes;
}

CancelScope::~CancelScope()
{
    --gScopes;
}

bool requestCancel(int signal) noexcept
{
    if (gScopes.load() == 0)
        return false;
    int expected = 0;
    return gSignal.compare_exchange_strong(expected, signal);
}

int cancelRequested() noexcept
{
    return gSignal.load();
}

void throwIfCancelled()
{
    if (const int sig = gSignal.load())
        throw CancelledError(sig);
}

void clearCancel() noexcept
{
    gSignal.store(0);
}

} // namespace vox
