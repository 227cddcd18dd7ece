// Bindings of the Scene: building, bulk arrays, running, energy, checkpoints, and the
// bonded-clump model's operations (bonds, suction, effects, lab time), which Python sees as
// methods of the scene. The tables are in tables.cpp.
#include <cmath>
#include <utility>
#include "../core/Checkpoint.hpp"
#include "../core/ClumpMassProperties.hpp"
#include "../dem/BondedClumpModel.hpp"
#include "../dem/StabilityGuard.hpp"
#include "bindings.hpp"

namespace rockfill::bindings {

namespace {
BondedClumpModel& model(Scene& s) { return BondedClumpModel::of(s); }

// ------------------------------------------------------------------ building
int addDisk(Scene& s, double x, double y, double r, int mat) { return s.addDisk(Vec2(x, y), r, mat); }

// Bulk creation: free disks, or clumps where consecutive equal labels in `clump` form one
// clump (label < 0: a free disk). Returns the body ids as a float64 buffer.
py::object addBodies(Scene& s, py::object xs, py::object ys, py::object rs, py::object labels, int mat) {
    const auto x = doubles(xs, "x"), y = doubles(ys, "y"), r = doubles(rs, "r"), l = doubles(labels, "clump");
    if (y.size() != x.size() || r.size() != x.size() || l.size() != x.size())
        throw InputError("addBodies: x, y, r and clump must have equal lengths (got " + str(x.size()) + ", " +
                         str(y.size()) + ", " + str(r.size()) + ", " + str(l.size()) + ")");
    // Validate every group first, then add: a bad disk leaves the scene untouched.
    std::vector<std::pair<std::size_t, std::size_t>> groups;
    for (std::size_t i = 0; i < x.size();) {
        std::size_t j = i + 1;
        if (l[i] >= 0)
            while (j < x.size() && l[j] == l[i]) ++j;
        groups.emplace_back(i, j);
        i = j;
    }
    s.checkMaterial(mat);
    const double rho = s.materials[mat].density;
    std::vector<std::vector<Vec2>> centres(groups.size());
    std::vector<std::vector<double>> radii(groups.size());
    for (std::size_t g = 0; g < groups.size(); ++g) {
        const auto [i, j] = groups[g];
        for (std::size_t k = i; k < j; ++k) {
            centres[g].emplace_back(x[k], y[k]);
            radii[g].push_back(r[k]);
        }
        try {
            clumpMassProperties(centres[g], radii[g], std::vector<double>(j - i, rho));
        } catch (const InputError& e) {
            throw InputError("disk " + str(i) + (j - i > 1 ? " (clump label " + str(l[i]) + ")" : "") + ": " + e.what());
        }
    }
    std::vector<double> ids;
    ids.reserve(groups.size());
    for (std::size_t g = 0; g < groups.size(); ++g) ids.push_back(s.addClump(centres[g], radii[g], mat));
    return bytesOf(ids);
}

int addClump(Scene& s, py::list xs, py::list ys, py::list rs, int mat) {
    const long n = py::len(xs);
    if (py::len(ys) != n || py::len(rs) != n) throw InputError("addClump: x, y and r lists must have equal lengths");
    std::vector<Vec2> c;
    std::vector<double> r;
    for (long i = 0; i < n; ++i) {
        c.emplace_back(py::extract<double>(xs[i]), py::extract<double>(ys[i]));
        r.push_back(py::extract<double>(rs[i]));
    }
    return s.addClump(c, r, mat);
}

int addWall(Scene& s, double px, double py_, double nx, double ny, int mat) { return s.addWall(Vec2(px, py_), Vec2(nx, ny), mat); }
void setBodyVelocity(Scene& s, int b, double vx, double vy, double w) { s.setBodyVelocity(b, Vec2(vx, vy), w); }
void setWallVelocity(Scene& s, int w, double vx, double vy) { s.setWallVelocity(w, Vec2(vx, vy)); }
void setWallPoint(Scene& s, int w, double x, double y) { s.setWallPoint(w, Vec2(x, y)); }
py::tuple xy(Vec2 v) { return py::make_tuple(v.x, v.y); }
const Wall& wall(Scene& s, int w) {
    s.checkWall(w);
    return s.walls[w];
}
py::tuple bodyMembers(Scene& s, int b) { s.checkBody(b); return py::make_tuple(s.bodies.firstDisk[b], s.bodies.nDisks[b]); }
int diskBody(Scene& s, int d) {
    if (d < 0 || d >= int(s.disks.size()))
        throw IndexError("disk id = " + str(d) + ": no such disk; valid ids are 0.." + str(int(s.disks.size()) - 1));
    return s.disks.body[d];
}

void setGrains(Scene& s, py::object g) {
    const auto v = doubles(g, "grain");
    if (v.size() != s.bodies.size())
        throw InputError("grain: " + str(v.size()) + " labels for " + str(s.bodies.size()) + " bodies");
    for (std::size_t i = 0; i < v.size(); ++i)
        if (v[i] < -1 || v[i] != std::floor(v[i]))
            throw InputError("grain[" + str(i) + "] = " + str(v[i]) + ": must be an integer >= 0, or -1 for none");
    for (std::size_t i = 0; i < v.size(); ++i) s.bodies.grain[i] = int(v[i]);
}

// ------------------------------------------------------------------ bulk arrays
template <class Arrays, class T>
using ArrayField = std::pair<const char*, std::vector<T> Arrays::*>;
template <class Arrays, class T>
ArrayField<Arrays, T> field(const char* name, std::vector<T> Arrays::*member) {
    return {name, member};
}

// The array called `name` among `fields` of `arrays`, as float64 bytes; InputError naming the
// allowed ones otherwise.
template <class Arrays, class... T>
py::object namedArray(const Arrays& arrays, const char* what, const std::string& name,
                      ArrayField<Arrays, T>... fields) {
    py::object found;
    std::string allowed;
    auto look = [&](const auto& f) {
        allowed += (allowed.empty() ? "" : ", ") + std::string(f.first);
        if (found.is_none() && name == f.first) found = bytesOfNumbers(arrays.*f.second);
    };
    (look(fields), ...);
    if (found.is_none()) throw InputError(std::string(what) + " array '" + name + "': allowed " + allowed);
    return found;
}

py::object diskArray(Scene& s, const std::string& name) {
    using D = DiskArrays;
    return namedArray(s.disks, "disk", name, field("x", &D::x), field("y", &D::y), field("r", &D::r),
                      field("body", &D::body), field("material", &D::material));
}

py::object bodyArray(Scene& s, const std::string& name) {
    using B = RigidBodyArrays;
    return namedArray(s.bodies, "body", name, field("x", &B::x), field("y", &B::y), field("theta", &B::theta),
                      field("vx", &B::vx), field("vy", &B::vy), field("omega", &B::omega), field("fx", &B::fx),
                      field("fy", &B::fy), field("torque", &B::torque), field("mass", &B::mass),
                      field("inertia", &B::inertia), field("nDisks", &B::nDisks), field("firstDisk", &B::firstDisk),
                      field("grain", &B::grain), field("blocked", &B::blocked));
}

// ------------------------------------------------------------------ running
void run(Scene& s, long n) {
    bool interruptedByPython = false;
    {
        ReleaseGIL nogil;
        s.run(n, [&]() {
            HoldGIL gil;
            if (PyErr_CheckSignals() != 0) interruptedByPython = true;
            return interruptedByPython;
        });
    }
    if (interruptedByPython) py::throw_error_already_set();
}
void stepOnce(Scene& s) { run(s, 1); }

py::list getEngines(Scene& s) {
    py::list l;
    for (auto& e : s.engines) l.append(e);
    return l;
}
void setEngines(Scene& s, py::list l) {
    std::vector<std::shared_ptr<Engine>> v;
    for (long i = 0; i < py::len(l); ++i) {
        py::extract<std::shared_ptr<Engine>> e(l[i]);
        if (!e.check())
            throw InputError("engines[" + str(i) + "]: not an engine (got " +
                             std::string(py::extract<std::string>(py::str(l[i].attr("__class__").attr("__name__")))) + ")");
        v.push_back(e());
    }
    s.engines = v;
}

// ------------------------------------------------------------------ energy, checkpoints
py::dict energyDict(Scene& s) {
    py::dict d;
    d["kinetic"] = s.kineticEnergy();
    d["elastic"] = s.elasticEnergy();
    d["damping"] = s.energy.dampingDissipated;
    d["friction"] = s.energy.frictionDissipated;
    d["gravityWork"] = s.energy.gravityWork;
    d["wallWork"] = s.energy.wallWork;
    d["bondBreakage"] = s.energy.bondBreakage;
    return d;
}
void resetEnergy(Scene& s) { s.energy = EnergyTotals(); }

void saveCheckpoint(Scene& s, const std::string& path, py::object data) { Checkpoint::save(s, path, bytesArg(data, "data")); }
py::object restoreCheckpoint(Scene& s, const std::string& path, bool recreateEngines) {
    return rawBytes(Checkpoint::restore(s, path, recreateEngines ? EngineRestore::Recreate : EngineRestore::MatchExisting));
}

// ------------------------------------------------------------------ bonded-clump model
void setBondState(Scene& s, py::object fn, py::object fs, py::object m, py::object intact, py::object dmg) {
    std::vector<ParallelBond>& bonds = model(s).bonds.list;
    const auto a = doubles(fn, "fn"), b = doubles(fs, "fs"), c = doubles(m, "moment"), d = doubles(intact, "intact"),
               e = doubles(dmg, "damage");
    for (const auto* v : {&a, &b, &c, &d, &e})
        if (v->size() != bonds.size())
            throw InputError("bond state: " + str(v->size()) + " values for " + str(bonds.size()) + " bonds");
    for (std::size_t i = 0; i < bonds.size(); ++i) {
        requireFinite("bond fn", a[i]);
        requireFinite("bond fs", b[i]);
        requireFinite("bond moment", c[i]);
        requireRange("bond damage", e[i], 0.0, 1.0);
        if (d[i] != 0.0 && d[i] != 1.0) throw InputError("bond intact = " + str(d[i]) + ": must be 0 or 1");
    }
    for (std::size_t i = 0; i < bonds.size(); ++i) {
        auto& k = bonds[i];
        k.fn = a[i];
        k.fs = b[i];
        k.moment = c[i];
        k.intact = std::uint8_t(d[i]);
        k.damage = e[i];
    }
}

void addBonds(Scene& s, py::object a, py::object b) {
    const auto va = doubles(a, "a"), vb = doubles(b, "b");
    if (va.size() != vb.size()) throw InputError("addBonds: a and b must have equal lengths");
    std::vector<std::pair<int, int>> pairs;
    for (std::size_t i = 0; i < va.size(); ++i) pairs.emplace_back(int(va[i]), int(vb[i]));
    model(s).addBonds(s, pairs);
}

void defineBondedClumpModel(SceneClass& c) {
    c.def("bondGrains", +[](Scene& s, double tolerance) { return model(s).bondGrains(s, tolerance); },
          (py::arg("tolerance") = 0.01))
        .def("addBond", +[](Scene& s, int a, int b) { return model(s).addBond(s, a, b); })
        .def("_addBonds", addBonds)
        .def("_setBondState", setBondState)
        .def("setBondProperties",
             +[](Scene& s, double kn, double ks, double tensile, double shear) {
                 model(s).setBondProperties(s, kn, ks, tensile, shear);
             },
             (py::arg("kn") = -1.0, py::arg("ks") = -1.0, py::arg("tensile") = -1.0, py::arg("shear") = -1.0))
        .def("_fragmentLabels", +[](Scene& s) { return bytesOfNumbers(model(s).bonds.fragmentLabels(s)); })
        .add_property("nBonds", +[](Scene& s) { return model(s).bonds.size(); })
        .add_property("nIntactBonds", +[](Scene& s) { return model(s).bonds.intact(); })
        .add_property("nBrokenBonds", +[](Scene& s) { return long(model(s).bonds.size()) - model(s).bonds.intact(); })
        .add_property("suction", +[](Scene& s) { return model(s).suction(); },
                      +[](Scene& s, double psi) { model(s).setSuction(s, psi); })
        .def("setSuction", +[](Scene& s, double psi) { model(s).setSuction(s, psi); })
        .def("setSuctionMap", +[](Scene& s, const SuctionStiffnessMap& m) { model(s).setSuctionMap(s, m); })
        .def("clearSuctionMap", +[](Scene& s) { model(s).clearSuctionMap(); })
        .add_property("hasSuctionMap", +[](Scene& s) { return model(s).hasSuctionMap; })
        .add_property("effects", +[](Scene& s) { return model(s).effects; })
        .def("setEffects", +[](Scene& s, const EffectParams& e) { model(s).setEffects(s, e); })
        .def("advanceLabTime", +[](Scene& s, double dtLab) { return model(s).advanceLabTime(s, dtLab); });
}
}  // namespace

SceneClass exportScene() {
    SceneClass c("Scene");
    c.def("addMaterial", &Scene::addMaterial)
        .def("setMaterial", &Scene::setMaterial, (py::arg("id"), py::arg("material"), py::arg("keepContactForces") = false))
        .def("material", &Scene::material, py::return_value_policy<py::copy_const_reference>())
        .def("addDisk", addDisk)
        .def("addClump", addClump)
        .def("_addBodies", addBodies)
        .def("addWall", addWall)
        .def("setBodyVelocity", setBodyVelocity)
        .def("setBodyBlocked", &Scene::setBodyBlocked)
        .def("setBodyGrain", &Scene::setBodyGrain)
        .def("setGrains", setGrains)
        .def("setFreeDiskRadius", &Scene::setFreeDiskRadius)
        .def("setWallVelocity", setWallVelocity)
        .def("setWallPoint", setWallPoint)
        .def("setWallLateral", &Scene::setWallLateral)
        .def("wallForce", +[](Scene& s, int w) { return xy(wall(s, w).force); })
        .def("wallPoint", +[](Scene& s, int w) { return xy(wall(s, w).point); })
        .def("wallNormal", +[](Scene& s, int w) { return xy(wall(s, w).normal); })
        .def("wallVelocity", +[](Scene& s, int w) { return xy(wall(s, w).velocity); })
        .def("wallMaterial", +[](Scene& s, int w) { return wall(s, w).material; })
        .def("wallLateral", +[](Scene& s, int w) { return wall(s, w).lateral; })
        .def("bodyMembers", bodyMembers)
        .def("diskBody", diskBody)
        .def("_diskArray", diskArray)
        .def("_bodyArray", bodyArray)
        .add_property("nDisks", +[](Scene& s) { return s.disks.size(); })
        .add_property("nBodies", +[](Scene& s) { return s.bodies.size(); })
        .add_property("nWalls", +[](Scene& s) { return s.walls.size(); })
        .add_property("nMaterials", +[](Scene& s) { return s.materials.size(); })
        .add_property("nPairs", +[](Scene& s) { return s.contacts.size() + s.wallContacts.size(); })
        .add_property("rebuilds", +[](Scene& s) { return s.grid.rebuilds; })
        .def("unbalancedForce", &Scene::unbalancedForce)
        .def("coordinationNumber", &Scene::coordinationNumber);
    // running and time
    c.add_property("engines", getEngines, setEngines)
        .def("run", run)
        .def("step", stepOnce)
        .add_property("dt", &Scene::dt, &Scene::setDt)
        .add_property("densityScaling", &Scene::densityScaling, &Scene::setDensityScaling)
        .def("setDtUnchecked", &Scene::setDtUnchecked)
        .def("criticalDt", &Scene::criticalDt)
        .def_readwrite("time", &Scene::time)
        .def_readwrite("iter", &Scene::iter)
        .def_readwrite("labTime", &Scene::labTime)
        .def_readwrite("stage", &Scene::stage)
        .def("checkStability", checkStability);
    // energy and checkpoints
    c.def("energy", energyDict)
        .def("resetEnergy", resetEnergy)
        .def_readwrite("trackEnergy", &Scene::trackEnergy)
        .def("_saveCheckpoint", saveCheckpoint)
        .def("_restoreCheckpoint", restoreCheckpoint);
    defineBondedClumpModel(c);
    return c;
}

}  // namespace rockfill::bindings
