// Engines run in order once per step (YADE's O.engines). Virtual dispatch happens once per
// engine per step, never inside a loop over bodies or contacts.
#pragma once
#include <string>

namespace rockfill {

class Scene;

class Engine {
public:
    virtual ~Engine() = default;
    virtual void action(Scene& scene) = 0;
    virtual std::string className() const = 0;
    bool dead = false;  // a dead engine is skipped
};

}  // namespace rockfill
