// The scene's extension point: what the core asks of the constitutive model above it (pkg/dem),
// so that the core keeps the state and its bookkeeping (bodies, walls, pair lists, time step,
// checkpoints) and knows none of the physics. The model also owns the state the core does not
// know (bonds, suction, effects) and saves it in checkpoints. Each Scene gets its model at
// construction from the factory that the model's layer registered when it was loaded.
#pragma once
#include <algorithm>
#include <memory>
#include <vector>
#include "Bodies.hpp"
#include "FrictPhys.hpp"
#include "Math.hpp"

namespace rockfill {

class Scene;
class ByteWriter;
class ByteReader;
struct Material;

// Spring stiffnesses summed per body, for the critical time step (Scene::criticalStep).
struct BodyStiffness {
    explicit BodyStiffness(const RigidBodyArrays& b) : kt(b.size(), 0.0), kr(b.size(), 0.0), bodies(b) {}
    // Springs kn, ks acting on `body` at `point` along the unit normal n.
    void add(int body, const FrictPhys& p, Vec2 point, Vec2 n) {
        const Vec2 arm = point - Vec2(bodies.x[body], bodies.y[body]);
        const Vec2 t(-n.y, n.x);
        kt[body] += std::max(p.kn, p.ks);
        const double an = cross(arm, n), as = cross(arm, t);
        kr[body] += p.kn * an * an + p.ks * as * as;
    }
    std::vector<double> kt, kr;  // translational, rotational

private:
    const RigidBodyArrays& bodies;
};

class SceneModel {
public:
    virtual ~SceneModel() = default;

    // Physics of a new or refreshed pair (the collider, Scene::refreshPhys), and of two bodies of
    // the given materials (what the critical step assumes for a body with no pair yet).
    virtual FrictPhys diskPairPhys(const Scene& s, int diskA, int diskB) const = 0;
    virtual FrictPhys wallPairPhys(const Scene& s, int wall, int disk) const = 0;
    virtual FrictPhys materialPairPhys(const Material& a, const Material& b) const = 0;
    // Scene::setMaterial(id, ..., keepContactForces): material `id` has just changed while the
    // pairs still hold their old physics; gives each touching pair involving it the reference
    // overlap that keeps its normal force under the new physics.
    virtual void keepContactForces(Scene& s, int material) const = 0;

    // Critical step: beta of the rolling springs at contacts, kr = beta ks r_eff^2 (0: none),
    // and the springs of the model's own links between bodies (bonds), added after the contacts.
    virtual double contactRollingStiffness() const = 0;
    virtual void addStiffness(const Scene& s, BodyStiffness& k) const = 0;
    // Unbalanced force: |force| and count of the model's own links, added after the contacts.
    virtual void addForceMagnitudes(double& sum, long& count) const = 0;
    // Elastic energy stored in the contacts and the model's own links, J.
    virtual double elasticEnergy(const Scene& s) const = 0;

    // Checkpoints: the model's state, between the collider and the time sections. After a read,
    // checkConsistent refuses indices out of range (ByteReader::fail) before anything uses them,
    // then rebuildIndices remakes what follows from the saved lists.
    virtual void write(ByteWriter& w) const = 0;
    virtual void read(ByteReader& r) = 0;
    virtual void checkConsistent(const Scene& s, const ByteReader& r) const = 0;
    virtual void rebuildIndices(const Scene& s) = 0;
};

// The factory new scenes take their model from; the model's layer sets it once, at load time.
using SceneModelFactory = std::unique_ptr<SceneModel> (*)();
bool setSceneModelFactory(SceneModelFactory f);  // returns true (for a static initializer)
std::unique_ptr<SceneModel> makeSceneModel();    // null while none is set

}  // namespace rockfill
