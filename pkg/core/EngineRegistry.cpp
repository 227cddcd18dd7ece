#include "EngineRegistry.hpp"
#include <stdexcept>
#include <vector>

namespace rockfill {

namespace {
// Filled by static initializers, hence a function-local static (initialized on first use).
std::vector<EngineClass>& registry() {
    static std::vector<EngineClass> classes;
    return classes;
}
}  // namespace

void registerEngineClass(EngineClass c) {
    if (findEngineClass(c.name)) throw std::logic_error("engine class '" + c.name + "' registered twice");
    registry().push_back(std::move(c));
}

const EngineClass* findEngineClass(const std::string& name) {
    for (const auto& c : registry())
        if (c.name == name) return &c;
    return nullptr;
}

}  // namespace rockfill
