// cloudbake/format/input.h — what `cloudbake` reads: a template, or a scene with the
// templates it names (each read once, relative to the scene file's folder).
#pragma once

#include "cloudbake/format/scene.h"
#include "cloudbake/format/template.h"

#include <string>
#include <vector>

namespace cloudbake::format {

enum class InputKind { Template, Scene };

struct Input {
    InputKind kind = InputKind::Template;
    std::string path;  // the template or scene file
    std::string text;  // its full text (stored in the grid's metadata)
    Template tmpl;     // when kind == Template
    Scene scene;       // when kind == Scene
    std::vector<Template> templates;  // a scene's templates, indexed by templateIndex
    std::vector<std::string> files;   // every file read (the input, and a scene's templates)

    const std::string& name() const { return kind == InputKind::Template ? tmpl.name : scene.name; }
    const char* kindName() const { return kind == InputKind::Template ? "template" : "scene"; }
};

// Largest template file a scene may name (a scene is not a way to read /dev/zero).
constexpr long long kMaxTemplateBytes = 64ll << 20;

// Parse a template or a scene from its text; a scene's templates are read from disk
// relative to the folder of `filename`, and a scene must place at least one cloud.
// Errors: Error(Usage) located in the file; a scene's missing template: Error(Input).
Input parseInput(const std::string& text, const std::string& filename);

// Read `path` (missing or unreadable: Error(Input)) and parseInput() it.
Input loadInput(const std::string& path);

} // namespace cloudbake::format
