// The watched call of watch.h: the library's work on its own thread, the Python thread
// polling for progress and signals.
#include "watch.h"

#include <algorithm>
#include <chrono>
#include <condition_variable>
#include <exception>
#include <mutex>
#include <thread>

namespace py = pybind11;

namespace cloudbake::python {
namespace {

// How often the waiting thread reports progress and checks for signals: often enough that
// Ctrl-C feels immediate, rarely enough that the callback costs nothing next to the work.
constexpr auto kPollInterval = std::chrono::milliseconds(50);

// A Python error saved while the work winds down, raised again once it has.
struct SavedError {
    PyObject *type = nullptr, *value = nullptr, *trace = nullptr;
    bool set() const { return type != nullptr; }
    void fetch() { PyErr_Fetch(&type, &value, &trace); }
    [[noreturn]] void restore()
    {
        PyErr_Restore(type, value, trace);
        type = value = trace = nullptr;
        throw py::error_already_set();
    }
};

} // namespace

void runWatched(const std::function<void()>& work, ProgressSink& sink, const py::object& progress)
{
    std::exception_ptr failure;
    std::mutex mutex;
    std::condition_variable finished;
    bool done = false;
    SavedError pyError;
    double reported = -1.0;
    {
        py::gil_scoped_release release;
        std::thread worker([&] {
            try {
                work();
            } catch (...) {
                failure = std::current_exception();
            }
            std::lock_guard<std::mutex> lock(mutex);
            done = true;
            finished.notify_all();
        });
        for (;;) {
            {
                std::unique_lock<std::mutex> lock(mutex);
                if (finished.wait_for(lock, kPollInterval, [&] { return done; })) break;
            }
            if (pyError.set()) continue;  // stopping: wait for the work to unwind
            py::gil_scoped_acquire gil;
            // Signal handlers run only on the main thread, in PyErr_CheckSignals: Ctrl-C
            // raises KeyboardInterrupt here, and the work stops at its next step.
            if (PyErr_CheckSignals() != 0) {
                pyError.fetch();
                sink.stop = true;
                continue;
            }
            const uint64_t total = sink.total.load();
            if (!progress.is_none() && total > 0) {
                const double fraction = std::min(1.0, double(sink.done.load()) / double(total));
                if (fraction != reported) {
                    reported = fraction;
                    if (!PyObject_CallFunction(progress.ptr(), "d", fraction)) {
                        pyError.fetch();
                        sink.stop = true;
                    }
                }
            }
        }
        worker.join();
    }
    if (pyError.set()) pyError.restore();
    if (failure) std::rethrow_exception(failure);
    if (!progress.is_none()) progress(1.0);
}

} // namespace cloudbake::python
