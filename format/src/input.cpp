// Bake input: a template, or a scene and its templates.
#include "cloudbake/format/input.h"

#include "cloudbake/error.h"

#include <map>
#include <sys/stat.h>

namespace cloudbake::format {
namespace {

std::string folderOf(const std::string& path)
{
    const auto slash = path.find_last_of('/');
    return slash == std::string::npos ? "" : path.substr(0, slash + 1);
}

// Raise a located message as an input error (exit 3): the file is missing, not malformed.
[[noreturn]] void failInput(const json::SourceRef& at, const std::string& message)
{
    try {
        at.fail(message);
    } catch (const Error& e) {
        throw Error(ExitCode::Input, e.what());
    }
}

// Reads each template a scene names once, by its path relative to the scene's folder.
class TemplateLoader {
public:
    TemplateLoader(const std::string& sceneFile, Input& in) : mFolder(folderOf(sceneFile)), mInput(in) {}

    size_t load(const std::string& rel, const json::SourceRef& at)
    {
        const std::string path = rel[0] == '/' ? rel : mFolder + rel;
        auto it = mIndex.find(path);
        if (it != mIndex.end()) return it->second;

        struct stat st;
        if (::stat(path.c_str(), &st) != 0) failInput(at, "cannot read template '" + path + "': no such file");
        if (!S_ISREG(st.st_mode)) failInput(at, "cannot read template '" + path + "': not a regular file");
        if (st.st_size > kMaxTemplateBytes) failInput(at, "cannot read template '" + path + "': larger than 64 MiB");
        std::string text;
        try {
            text = json::readFile(path);
        } catch (const Error& e) {
            failInput(at, std::string("cannot read template: ") + e.what());
        }
        const json::Value root = json::parse(text, path);
        if (!isTemplateDocument(root))
            at.fail("'" + path + "' is not a template (it has no \"ellipsoids\" or \"meshes\"); scenes cannot nest");
        mInput.templates.push_back(parseTemplate(root, path));
        loadMeshes(mInput.templates.back());
        mInput.files.push_back(path);
        mIndex[path] = mInput.templates.size() - 1;
        return mInput.templates.size() - 1;
    }

private:
    std::string mFolder;
    Input& mInput;
    std::map<std::string, size_t> mIndex;
};

} // namespace

Input parseInput(const std::string& text, const std::string& filename)
{
    Input in;
    in.path = filename;
    in.text = text;
    in.files.push_back(filename);
    const json::Value root = json::parse(text, filename);
    if (root.kind != json::Kind::Object)
        json::fail(filename, root.loc, "/", "found " + root.describe() + ", expected an object (a template or a scene)");
    if (!isTemplateDocument(root) && (root.find("clouds") || root.find("fields") || root.find("weather"))) {
        in.kind = InputKind::Scene;
        in.scene = parseScene(root, filename);
        if (in.scene.clouds.empty() && in.scene.fields.empty() && !in.scene.weather)
            json::fail(filename, root.loc, "/",
                       "found a scene without clouds, expected a non-empty \"clouds\" or \"fields\" array or a \"weather\" map "
                       "(or \"ellipsoids\" or \"meshes\" for a template)");
        TemplateLoader loader(filename, in);
        for (CloudPlacement& c : in.scene.clouds) c.templateIndex = loader.load(c.templatePath, c.templateRef);
        for (FieldSpec& f : in.scene.fields) f.templateIndex = loader.load(f.templatePath, f.templateRef);
        if (in.scene.weather) {
            WeatherSpec& w = *in.scene.weather;
            for (WeatherTemplate& t : w.templates) t.templateIndex = loader.load(t.path, t.ref);
            if (!w.map.empty()) w.mapPath = w.map[0] == '/' ? w.map : folderOf(filename) + w.map;
        }
    } else {
        // A template, or neither: report what a template needs (the common case).
        in.kind = InputKind::Template;
        in.tmpl = parseTemplate(root, filename);
        loadMeshes(in.tmpl);
    }
    return in;
}

Input loadInput(const std::string& path)
{
    if (path == json::kStdinPath) {
        Input in = parseInput(json::readFile(path), json::kStdinName);
        in.files.erase(in.files.begin());  // standard input is no file an output could overwrite
        return in;
    }
    struct stat st;
    if (::stat(path.c_str(), &st) == 0 && S_ISDIR(st.st_mode))
        throw Error(ExitCode::Input, path + ": is a folder, expected a template or scene file");
    return parseInput(json::readFile(path), path);
}

} // namespace cloudbake::format
