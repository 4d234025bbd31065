// cloudbake/cli.h — CLI11 parsing with cloudbake's error conventions (docs/FORMATS.md), shared by
// both executables: --help and --version print and exit 0; any parse error becomes
// Error(ExitCode::Usage) "message (see PROGRAM --help)". Header-only: only the
// executables include CLI11.
#pragma once

#include "cloudbake/error.h"

#include <CLI/CLI.hpp>

#include <optional>
#include <string>

namespace cloudbake {

// Parse argv into `app`. Returns an exit status when the program should stop at once
// (help or version printed), nothing when it should go on.
inline std::optional<int> parseCommandLine(CLI::App& app, int argc, char** argv, const std::string& program)
{
    // "Usage: cloudbake [OPTIONS] …", not the path the program was started by.
    app.name(program);
    try {
        app.parse(argc, argv);
    } catch (const CLI::CallForHelp& e) {
        return app.exit(e);
    } catch (const CLI::CallForVersion& e) {
        return app.exit(e);
    } catch (const CLI::ParseError& e) {
        throwUsage(std::string(e.what()) + " (see " + program + " --help)");
    }
    return std::nullopt;
}

} // namespace cloudbake
