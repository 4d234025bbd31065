// cloudbake/format/dump.h — a parsed template or scene written back as JSON, every default
// filled in: what `cloudbake --print-input` and `cloudrender --print-scene` show, so a user
// sees the values a file resolves to (and the format tests compare programs by it). Nothing
// that would change the meaning when read back: no `variation` the template did not have,
// no gradient beside a constant background colour, so the printout is itself a valid file.
#pragma once

#include "cloudbake/format/scene.h"
#include "cloudbake/format/template.h"

#include <string>

namespace cloudbake::format {

std::string toJson(const Template& t);

enum class SceneParts { All, Render };
// All: every section; Render: camera, sun, background, shading.
std::string toJson(const Scene& s, SceneParts parts = SceneParts::All);

} // namespace cloudbake::format
