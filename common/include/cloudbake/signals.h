// cloudbake/signals.h — interruption (SIGINT, SIGTERM) without leftovers.
//
// installSignalHandlers() makes SIGINT/SIGTERM unlink every registered temporary file
// (unlink is async-signal-safe) and _exit(128 + signal) at once: no partial output and
// no temporary file is left, whatever the program was doing (even inside OpenVDB's
// writer). Only AtomicOutput registers paths.
#pragma once

namespace cloudbake {

void installSignalHandlers();

// Register/unregister a temporary path to delete on interruption. At most 16 at once.
// Thread-safe with respect to the handler (lock-free slots).
int registerTempPath(const char* path);
void unregisterTempPath(int slot);

// A function the handler calls, after unlinking and before exiting, to say on `fd` what the
// interruption left undone (a sequence's missing frames). It must be async-signal-safe
// (write(2) and plain memory reads only). nullptr: none.
using InterruptReport = void (*)(int fd);
void setInterruptReport(InterruptReport report);

} // namespace cloudbake
