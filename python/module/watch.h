// watch.h — a long call of the library run the way bake() and render() run it: on a thread of
// its own without the GIL, while the calling (Python) thread reports progress and checks for
// Ctrl-C.
#pragma once

#include "cloudbake/progress.h"

#include <pybind11/pybind11.h>

#include <functional>

namespace cloudbake::python {

// Run `work` (which counts its steps into `sink` and stops when sink.stop is set, throwing
// Error(Interrupted)) on a new thread, the GIL released. Every 50 ms the calling thread, with
// the GIL, checks for signals (Ctrl-C: KeyboardInterrupt) and calls progress(fraction) when
// the fraction changed (progress may be None); either raising sets sink.stop, waits for the
// work to unwind and raises that error. Otherwise the work's own exception is rethrown; on
// success progress(1.0) is called last.
void runWatched(const std::function<void()>& work, ProgressSink& sink, const pybind11::object& progress);

} // namespace cloudbake::python
