// cloudbake/error.h — the user-error channel shared by both executables.
//
// Exit codes (docs/FORMATS.md, "Exit codes"): usage and template errors 2, unreadable or
// invalid input files 3, a refused resource limit 4, output failures 5, interruption 130
// (SIGINT) or 143 (SIGTERM). Programmer errors are assertions, not Errors.
#pragma once

#include <stdexcept>
#include <string>

namespace cloudbake {

enum class ExitCode : int {
    Ok = 0,
    Failure = 1,      // unexpected internal failure
    Usage = 2,        // bad flags, bad template or scene
    Input = 3,        // unreadable input file (template, scene, a scene's template), invalid VDB
    Limit = 4,        // refused resource limit
    Output = 5,       // could not write the output
    Interrupted = 130 // SIGINT (SIGTERM gives 143)
};

// A user-facing error: the message is complete ("file:line:col: /ptr: found X, expected Y").
// The program name is prefixed by reportError(), not stored here.
class Error : public std::runtime_error {
public:
    Error(ExitCode code, const std::string& message) : std::runtime_error(message), mCode(code) {}
    ExitCode code() const { return mCode; }

private:
    ExitCode mCode;
};

[[noreturn]] inline void throwUsage(const std::string& m) { throw Error(ExitCode::Usage, m); }
[[noreturn]] inline void throwInput(const std::string& m) { throw Error(ExitCode::Input, m); }
[[noreturn]] inline void throwLimit(const std::string& m) { throw Error(ExitCode::Limit, m); }
[[noreturn]] inline void throwOutput(const std::string& m) { throw Error(ExitCode::Output, m); }

// Print "program: message" to stderr and return the exit status to use.
int reportError(const char* program, const Error& e);

// Run a CLI body, mapping Error and unexpected exceptions (std::bad_alloc → Limit)
// to messages and exit codes. Every main() is `return cloudbake::runMain("x", [&]{...});`.
template <typename F>
int runMain(const char* program, F&& body);

} // namespace cloudbake

#include <cstdio>
#include <new>

namespace cloudbake {
template <typename F>
int runMain(const char* program, F&& body)
{
    try {
        return body();
    } catch (const Error& e) {
        return reportError(program, e);
    } catch (const std::bad_alloc&) {
        std::fprintf(stderr, "%s: out of memory\n", program);
        return static_cast<int>(ExitCode::Limit);
    } catch (const std::exception& e) {
        std::fprintf(stderr, "%s: internal error: %s\n", program, e.what());
        return static_cast<int>(ExitCode::Failure);
    }
}
} // namespace cloudbake
