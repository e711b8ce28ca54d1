#pragma once
// Cooperative cancellation of a long bake. The signal handlers (io/atomic_file.cpp) request it while a
// CancelScope is open (bake::bake opens one from after the load until the write); the stages that loop for long
// (the GPU tile loop, the CPU reference, and the bake between its stages) call throwIfCancelled() between units
// of work, so the bake unwinds normally: Vulkan objects are
// freed and temporaries removed. Outside a scope, or at a second signal, the handler removes the temporaries
// and the process dies of the signal at once, as before.
#include "core/error.h"

namespace vox
{

// Thrown by throwIfCancelled(); carries the signal that asked for it (ExitCode::Cancelled).
struct CancelledError : Error
{
    explicit CancelledError(int signal);
    int signal;
};

// Open while a bake polls for cancellation. Not nested across threads: one bake per process at a time polls.
class CancelScope
{
public:
    CancelScope();
    ~CancelScope();
    CancelScope(const CancelScope&) = delete;
    CancelScope& operator=(const CancelScope&) = delete;
};

// Async-signal-safe: records `signal` and returns true when a CancelScope is open and no cancellation was
// requested yet; otherwise false (the handler then takes the immediate path).
bool requestCancel(int signal) noexcept;

// The signal of a pending request, or 0.
int cancelRequested() noexcept;

// Throws CancelledError when a cancellation is pending.
void throwIfCancelled();

// Forgets a pending request (tests, and a front end that carries on after a cancelled bake).
void clearCancel() noexcept;

} // namespace vox
