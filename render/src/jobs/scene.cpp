#include "cloudbake/render/scene.h"

namespace cloudbake::render {

RenderScene::RenderScene() : RenderScene(format::defaultScene()) {}

RenderScene::RenderScene(const format::Scene& s) : camera(s.camera), sun(s.sun), background(s.background), shading(s.shading), ocean(s.ocean)
{
}

RenderScene readScene(const std::string& path) { return RenderScene(format::readScene(path)); }

RenderScene parseScene(const std::string& text, const std::string& filename)
{
    return RenderScene(format::parseScene(text, filename));
}

} // namespace cloudbake::render
