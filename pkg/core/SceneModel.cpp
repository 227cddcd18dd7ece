#include "SceneModel.hpp"

namespace rockfill {

namespace {
SceneModelFactory& factory() {
    static SceneModelFactory f = nullptr;
    return f;
}
}  // namespace

bool setSceneModelFactory(SceneModelFactory f) {
    factory() = f;
    return true;
}

std::unique_ptr<SceneModel> makeSceneModel() { return factory() ? factory()() : nullptr; }

}  // namespace rockfill
