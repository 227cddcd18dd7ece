// Python bindings (Boost.Python, as YADE). Only plumbing here: conversions, the GIL, errors.
// Bulk data crosses as raw float64 buffers that the Python package turns into numpy arrays,
// so no Python loop over bodies is ever needed.
#include <Python.h>
#include <boost/python.hpp>
#include <array>
#include <cmath>
#include <cstring>
#include <memory>
#include <string>
#include <vector>
#ifdef _OPENMP
#include <omp.h>
#endif
#include "../core/Checkpoint.hpp"
#include "../core/ClumpMassProperties.hpp"
#include "../core/Engines.hpp"
#include "../core/Error.hpp"
#include "../core/Scene.hpp"
#include "../core/StabilityGuard.hpp"
#include "../dem/InteractionLoop.hpp"
#include "../dem/NewtonIntegrator.hpp"

namespace py = boost::python;
using namespace rockfill;

namespace {

// ------------------------------------------------------------------ errors
void translateInput(const InputError& e) { PyErr_SetString(PyExc_ValueError, e.what()); }
void translateIndex(const IndexError& e) { PyErr_SetString(PyExc_IndexError, e.what()); }
void translateSim(const SimulationError& e) { PyErr_SetString(PyExc_RuntimeError, e.what()); }

// rockfill.StabilityError (a RuntimeError) with the diagnostic's step, criterion, bodies, disks.
PyObject* stabilityErrorType = nullptr;
void translateStability(const StabilityError& e) {
    py::object type(py::handle<>(py::borrowed(stabilityErrorType)));
    py::object err = type(std::string(e.what()));
    err.attr("step") = e.iter;
    err.attr("criterion") = e.criterion;
    py::list bodies, disks;
    for (int b : e.bodies) bodies.append(b);
    for (int d : e.disks) disks.append(d);
    err.attr("bodies") = bodies;
    err.attr("disks") = disks;
    PyErr_SetObject(stabilityErrorType, err.ptr());
}

// ------------------------------------------------------------------ GIL
struct ReleaseGIL {
    PyThreadState* state;
    ReleaseGIL() : state(PyEval_SaveThread()) {}
    ~ReleaseGIL() { PyEval_RestoreThread(state); }
};
struct HoldGIL {
    PyGILState_STATE state;
    HoldGIL() : state(PyGILState_Ensure()) {}
    ~HoldGIL() { PyGILState_Release(state); }
};

// ------------------------------------------------------------------ buffers
std::vector<double> doubles(py::object o, const char* name) {
    Py_buffer view;
    if (PyObject_GetBuffer(o.ptr(), &view, PyBUF_C_CONTIGUOUS | PyBUF_FORMAT) != 0) py::throw_error_already_set();
    std::unique_ptr<Py_buffer, void (*)(Py_buffer*)> guard(&view, PyBuffer_Release);
    if (view.itemsize != 8 || !view.format || std::string(view.format) != "d")
        throw InputError(std::string(name) + ": expected a contiguous float64 buffer, got format '" +
                         (view.format ? view.format : "?") + "'");
    std::vector<double> v(std::size_t(view.len / 8));
    std::memcpy(v.data(), view.buf, std::size_t(view.len));
    return v;
}

py::object bytesOf(const std::vector<double>& v);

// A table as rows of N doubles: row(item) gives one row; keep(item) filters.
template <std::size_t N, class Items, class Keep, class Row>
py::object tableOf(const Items& items, Keep keep, Row row) {
    std::vector<double> v;
    v.reserve(items.size() * N);
    for (const auto& k : items) {
        if (!keep(k)) continue;
        const std::array<double, N> r = row(k);
        v.insert(v.end(), r.begin(), r.end());
    }
    return bytesOf(v);
}

py::object rawBytes(const std::string& s) {
    PyObject* b = PyBytes_FromStringAndSize(s.data(), Py_ssize_t(s.size()));
    if (!b) py::throw_error_already_set();
    return py::object(py::handle<>(b));
}

std::string bytesArg(py::object o, const char* name) {
    char* p = nullptr;
    Py_ssize_t n = 0;
    if (!PyBytes_Check(o.ptr()) || PyBytes_AsStringAndSize(o.ptr(), &p, &n) != 0)
        throw InputError(std::string(name) + ": expected bytes");
    return std::string(p, std::size_t(n));
}

py::object bytesOf(const std::vector<double>& v) {
    PyObject* b = PyBytes_FromStringAndSize(reinterpret_cast<const char*>(v.data()), Py_ssize_t(v.size() * 8));
    if (!b) py::throw_error_already_set();
    return py::object(py::handle<>(b));
}

// ------------------------------------------------------------------ Scene helpers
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
py::tuple wallForce(Scene& s, int w) { s.checkWall(w); return py::make_tuple(s.walls[w].force.x, s.walls[w].force.y); }
py::tuple wallPoint(Scene& s, int w) { s.checkWall(w); return py::make_tuple(s.walls[w].point.x, s.walls[w].point.y); }
py::tuple wallNormal(Scene& s, int w) { s.checkWall(w); return py::make_tuple(s.walls[w].normal.x, s.walls[w].normal.y); }
py::tuple wallVelocity(Scene& s, int w) { s.checkWall(w); return py::make_tuple(s.walls[w].velocity.x, s.walls[w].velocity.y); }
int wallMaterial(Scene& s, int w) { s.checkWall(w); return s.walls[w].material; }
py::tuple bodyMembers(Scene& s, int b) { s.checkBody(b); return py::make_tuple(s.bodies.firstDisk[b], s.bodies.nDisks[b]); }
int diskBody(Scene& s, int d) {
    if (d < 0 || d >= int(s.disks.size()))
        throw IndexError("disk id = " + str(d) + ": no such disk; valid ids are 0.." + str(int(s.disks.size()) - 1));
    return s.disks.body[d];
}

py::object diskArray(Scene& s, const std::string& name) {
    const auto& D = s.disks;
    if (name == "x") return bytesOf(D.x);
    if (name == "y") return bytesOf(D.y);
    if (name == "r") return bytesOf(D.r);
    if (name == "body") return bytesOf(std::vector<double>(D.body.begin(), D.body.end()));
    if (name == "material") return bytesOf(std::vector<double>(D.material.begin(), D.material.end()));
    throw InputError("disk array '" + name + "': allowed x, y, r, body, material");
}

py::object bodyArray(Scene& s, const std::string& name) {
    const auto& B = s.bodies;
    if (name == "x") return bytesOf(B.x);
    if (name == "y") return bytesOf(B.y);
    if (name == "theta") return bytesOf(B.theta);
    if (name == "vx") return bytesOf(B.vx);
    if (name == "vy") return bytesOf(B.vy);
    if (name == "omega") return bytesOf(B.omega);
    if (name == "fx") return bytesOf(B.fx);
    if (name == "fy") return bytesOf(B.fy);
    if (name == "torque") return bytesOf(B.torque);
    if (name == "mass") return bytesOf(B.mass);
    if (name == "inertia") return bytesOf(B.inertia);
    if (name == "nDisks") return bytesOf(std::vector<double>(B.nDisks.begin(), B.nDisks.end()));
    if (name == "firstDisk") return bytesOf(std::vector<double>(B.firstDisk.begin(), B.firstDisk.end()));
    if (name == "grain") return bytesOf(std::vector<double>(B.grain.begin(), B.grain.end()));
    if (name == "blocked") return bytesOf(std::vector<double>(B.blocked.begin(), B.blocked.end()));
    throw InputError("body array '" + name +
                     "': allowed x, y, theta, vx, vy, omega, fx, fy, torque, mass, inertia, nDisks, firstDisk, grain, blocked");
}

// Rows of 12: a, b, x, y, nx, ny, fn, fs, fx, fy (force on b), kn, ks. Only touching pairs
// unless all=True.
py::object contactTable(Scene& s, bool all) {
    return tableOf<12>(s.contacts, [&](const DiskContact& k) { return all || k.touching; }, [](const DiskContact& k) {
        return std::array<double, 12>{double(k.a), double(k.b), k.point.x, k.point.y, k.normal.x, k.normal.y,
                                      k.fn, k.fs, k.force.x, k.force.y, k.phys.kn, k.phys.ks};
    });
}

// Rows of 11: wall, disk, x, y, nx, ny, fn, fs, fx, fy (force on the disk), kn.
py::object wallContactTable(Scene& s, bool all) {
    return tableOf<11>(s.wallContacts, [&](const WallContact& k) { return all || k.touching; }, [&](const WallContact& k) {
        const Vec2 n = s.walls[k.wall].normal;
        return std::array<double, 11>{double(k.wall), double(k.disk), k.point.x, k.point.y, n.x, n.y,
                                      k.fn, k.fs, k.force.x, k.force.y, k.phys.kn};
    });
}

// Rows of 20: a, b, grain, intact, x, y, nx, ny, fn, fs, moment, sigma, tau, kn, ks,
// tensile, shear, strengthFactor, damage, radius.
py::object bondTable(Scene& s) {
    return tableOf<20>(s.bonds, [](const ParallelBond&) { return true; }, [](const ParallelBond& k) {
        return std::array<double, 20>{double(k.a), double(k.b), double(k.grain), double(k.intact), k.point.x, k.point.y,
                                      k.normal.x, k.normal.y, k.fn, k.fs, k.moment, k.sigma, k.tau, k.kn, k.ks,
                                      k.tensile, k.shear, k.strengthFactor, k.damage, k.radius};
    });
}

// Rows of 14: iter, time, labTime, stage, bond, a, b, grain, mode, x, y, sigma, tau, damage.
py::object breakTable(Scene& s) {
    return tableOf<14>(s.breakEvents, [](const BondBreakEvent&) { return true; }, [](const BondBreakEvent& e) {
        return std::array<double, 14>{double(e.iter), e.time, e.labTime, double(e.stage), double(e.bond), double(e.a),
                                      double(e.b), double(e.grain), double(e.mode), e.x, e.y, e.sigma, e.tau, e.damage};
    });
}

py::list suctionLog(Scene& s) {
    py::list l;
    for (const auto& c : s.suctionLog) {
        py::dict d;
        d["iter"] = c.iter;
        d["time"] = c.time;
        d["labTime"] = c.labTime;
        d["stage"] = c.stage;
        d["before"] = c.before;
        d["after"] = c.after;
        d["bondKn"] = c.bondKn;
        l.append(d);
    }
    return l;
}

py::object fragmentLabels(Scene& s) {
    const auto l = s.fragmentLabels();
    return bytesOf(std::vector<double>(l.begin(), l.end()));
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

EffectParams getEffects(Scene& s) { return s.effects; }

SuctionStiffnessMap mapTable(py::list psi, py::list k) {
    std::vector<double> p, q;
    for (long i = 0; i < py::len(psi); ++i) p.push_back(py::extract<double>(psi[i]));
    for (long i = 0; i < py::len(k); ++i) q.push_back(py::extract<double>(k[i]));
    return SuctionStiffnessMap::table(p, q);
}
py::list mapPoints(SuctionStiffnessMap& m, bool suctions) {
    py::list l;
    for (double v : suctions ? m.psi : m.k) l.append(v);
    return l;
}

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

// ------------------------------------------------------------------ checkpoints
void saveCheckpoint(Scene& s, const std::string& path, py::object data) { Checkpoint::save(s, path, bytesArg(data, "data")); }
py::object restoreCheckpoint(Scene& s, const std::string& path, bool recreateEngines) {
    return rawBytes(Checkpoint::restore(s, path, recreateEngines ? EngineRestore::Recreate : EngineRestore::MatchExisting));
}

// StabilityGuard settings, checked when set (and left as they were when refused).
template <class T, T StabilityGuard::*M>
T getGuard(StabilityGuard& g) { return g.*M; }
template <class T, T StabilityGuard::*M>
void setGuard(StabilityGuard& g, T v) {
    const T old = g.*M;
    g.*M = v;
    try {
        g.validate();
    } catch (...) {
        g.*M = old;
        throw;
    }
}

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

// ------------------------------------------------------------------ functors and engines
struct Functor {
    FunctorKind kind;
    explicit Functor(FunctorKind k) : kind(k) {}
    std::string name() const { return functorName(kind); }
};
template <FunctorKind K>
struct FunctorTag : Functor {
    FunctorTag() : Functor(K) {}
};

std::vector<FunctorKind> kinds(py::list l, const char* what, const char* prefix) {
    std::vector<FunctorKind> v;
    for (long i = 0; i < py::len(l); ++i) {
        py::extract<Functor&> f(l[i]);
        if (!f.check()) throw InputError(std::string("InteractionLoop ") + what + "[" + str(i) + "]: not a functor");
        const std::string n = f().name();
        if (n.rfind(prefix, 0) != 0)
            throw InputError(std::string("InteractionLoop ") + what + "[" + str(i) + "] = " + n + ": expected an " + prefix +
                             " functor in this list");
        v.push_back(f().kind);
    }
    return v;
}

std::shared_ptr<InteractionLoop> makeLoop(py::list g, py::list p, py::list l) {
    auto loop = std::make_shared<InteractionLoop>();
    loop->geomFunctors = kinds(g, "geometry functors", "Ig2_");
    loop->physFunctors = kinds(p, "physics functors", "Ip2_");
    loop->lawFunctors = kinds(l, "law functors", "Law2_");
    return loop;
}

// Runs a Python callable (or code string in __main__) every iterPeriod steps.
class PyRunner : public Engine {
public:
    py::object command;
    long iterPeriod = 1;
    void action(Scene& s) override {
        if (iterPeriod <= 0) throw InputError("PyRunner.iterPeriod = " + str(iterPeriod) + ": must be >= 1");
        if (s.iter % iterPeriod != 0) return;
        HoldGIL gil;
        try {
            if (PyCallable_Check(command.ptr()))
                command();
            else {
                py::object main = py::import("__main__");
                py::exec(py::extract<std::string>(command)().c_str(), main.attr("__dict__"));
            }
        } catch (const py::error_already_set&) {
            PyObject *t, *v, *tb;
            PyErr_Fetch(&t, &v, &tb);
            PyErr_NormalizeException(&t, &v, &tb);
            std::string msg = "PyRunner command failed";
            if (v) {
                PyObject* s = PyObject_Str(v);
                if (s) {
                    msg += ": " + std::string(PyUnicode_AsUTF8(s));
                    Py_DECREF(s);
                }
            }
            Py_XDECREF(t);
            Py_XDECREF(v);
            Py_XDECREF(tb);
            throw SimulationError(msg);
        }
    }
    std::string className() const override { return "PyRunner"; }
};

py::tuple getGravity(NewtonIntegrator& n) { return py::make_tuple(n.gravity.x, n.gravity.y); }
void setGravity(NewtonIntegrator& n, py::object g) {
    const double gx = py::extract<double>(g[0]), gy = py::extract<double>(g[1]);
    requireFinite("NewtonIntegrator.gravity x", gx);
    requireFinite("NewtonIntegrator.gravity y", gy);
    n.gravity = Vec2(gx, gy);
}

// Engine attributes are checked when set, so a bad value fails at the line that sets it.
double getDamping(NewtonIntegrator& n) { return n.damping; }
void setDamping(NewtonIntegrator& n, double v) {
    requireRange("NewtonIntegrator.damping", v, 0.0, 1.0);
    n.damping = v;
}
double getVerlet(GridCollider& c) { return c.verletDist; }
void setVerlet(GridCollider& c, double v) {
    if (!std::isfinite(v) || v == 0.0)
        throw InputError("GridCollider.verletDist = " + str(v) +
                         ": must be finite and non-zero (> 0: margin in m; < 0: fraction of the mean radius)");
    c.verletDist = v;
}
double getSafety(GlobalStiffnessTimeStepper& t) { return t.safety; }
void setSafety(GlobalStiffnessTimeStepper& t, double v) {
    if (!(std::isfinite(v) && v > 0.0 && v <= 1.0))
        throw InputError("GlobalStiffnessTimeStepper.safety = " + str(v) + ": allowed range is (0, 1]");
    t.safety = v;
}
long getInterval(GlobalStiffnessTimeStepper& t) { return t.interval; }
void setInterval(GlobalStiffnessTimeStepper& t, long v) {
    if (v < 1) throw InputError("GlobalStiffnessTimeStepper.interval = " + str(v) + ": must be >= 1");
    t.interval = v;
}

void setNumThreads(int n) {
    if (n < 1) throw InputError("number of threads = " + str(n) + ": must be >= 1");
#ifdef _OPENMP
    omp_set_num_threads(n);
#endif
}
int numThreads() {
#ifdef _OPENMP
    return omp_get_max_threads();
#else
    return 1;
#endif
}


}  // namespace

BOOST_PYTHON_MODULE(_rockfill) {
    py::register_exception_translator<InputError>(translateInput);
    py::register_exception_translator<IndexError>(translateIndex);
    py::register_exception_translator<SimulationError>(translateSim);
    // Registered after its base: Boost.Python tries the latest translator first.
    stabilityErrorType = PyErr_NewExceptionWithDoc(
        "rockfill.StabilityError",
        "The stability guard stopped a run (NaN or inf, time step above critical, runaway speed, overlap or energy); "
        "attributes step, criterion, bodies, disks.",
        PyExc_RuntimeError, nullptr);
    py::scope().attr("StabilityError") = py::object(py::handle<>(py::borrowed(stabilityErrorType)));
    py::register_exception_translator<StabilityError>(translateStability);

    py::def("setNumThreads", setNumThreads);
    py::def("numThreads", numThreads);

    py::enum_<MaterialType>("MaterialType")
        .value("FrictMat", MaterialType::FrictMat)
        .value("BondedClumpMat", MaterialType::BondedClumpMat);
    py::class_<Material>("Material")
        .def_readwrite("type", &Material::type)
        .def_readwrite("density", &Material::density)
        .def_readwrite("kn", &Material::kn)
        .def_readwrite("ks", &Material::ks)
        .def_readwrite("mu", &Material::mu)
        .add_property("bondKn", +[](Material& m) { return m.bond.kn; }, +[](Material& m, double v) { m.bond.kn = v; })
        .add_property("bondKs", +[](Material& m) { return m.bond.ks; }, +[](Material& m, double v) { m.bond.ks = v; })
        .add_property("bondTensile", +[](Material& m) { return m.bond.tensile; }, +[](Material& m, double v) { m.bond.tensile = v; })
        .add_property("bondShear", +[](Material& m) { return m.bond.shear; }, +[](Material& m, double v) { m.bond.shear = v; })
        .add_property("radiusMultiplier", +[](Material& m) { return m.bond.radiusMultiplier; },
                      +[](Material& m, double v) { m.bond.radiusMultiplier = v; })
        .def("validate", &Material::validate);

    py::class_<EffectParams>("EffectParams")
        .def_readwrite("weakeningLoss", &EffectParams::weakeningLoss)
        .def_readwrite("weakeningSuction", &EffectParams::weakeningSuction)
        .def_readwrite("corrosionRate", &EffectParams::corrosionRate)
        .def_readwrite("corrosionExponent", &EffectParams::corrosionExponent)
        .def_readwrite("corrosionThreshold", &EffectParams::corrosionThreshold)
        .def_readwrite("corrosionSuction", &EffectParams::corrosionSuction)
        .def_readwrite("weibullModulus", &EffectParams::weibullModulus)
        .def_readwrite("weibullSize", &EffectParams::weibullSize)
        .def_readwrite("weibullSeed", &EffectParams::weibullSeed)
        .def_readwrite("sideWallFriction", &EffectParams::sideWallFriction)
        .def_readwrite("rollingCoefficient", &EffectParams::rollingCoefficient)
        .def_readwrite("rollingStiffness", &EffectParams::rollingStiffness)
        .def("validate", &EffectParams::validate);
    py::def("weibullStrengthFactor", +[](const EffectParams& p, long grain, double d) {
        return weibullStrengthFactor(p, std::uint64_t(grain), d);
    });

    py::class_<SuctionStiffnessMap>("SuctionStiffnessMap", py::no_init)
        .def("table", mapTable).staticmethod("table")
        .def("parametric", &SuctionStiffnessMap::parametric).staticmethod("parametric")
        .def("study", &SuctionStiffnessMap::study).staticmethod("study")
        .def("__call__", &SuctionStiffnessMap::operator())
        .add_property("kind", +[](SuctionStiffnessMap& m) { return m.kind == SuctionStiffnessMap::Kind::Table ? "table" : "parametric"; })
        .add_property("suctions", +[](SuctionStiffnessMap& m) { return mapPoints(m, true); })
        .add_property("stiffnesses", +[](SuctionStiffnessMap& m) { return mapPoints(m, false); });
    py::def("kelvinSuction", kelvinSuction, (py::arg("relativeHumidity"), py::arg("temperature") = 293.15));
    py::def("relativeHumidityFromSuction", relativeHumidityFromSuction, (py::arg("suction"), py::arg("temperature") = 293.15));

    py::class_<Engine, std::shared_ptr<Engine>, boost::noncopyable>("Engine", py::no_init)
        .def_readwrite("dead", &Engine::dead)
        .add_property("className", &Engine::className);
    py::class_<ForceResetter, py::bases<Engine>, std::shared_ptr<ForceResetter>, boost::noncopyable>("ForceResetter");
    py::class_<GridCollider, py::bases<Engine>, std::shared_ptr<GridCollider>, boost::noncopyable>("GridCollider")
        .add_property("verletDist", getVerlet, setVerlet);
    py::class_<GlobalStiffnessTimeStepper, py::bases<Engine>, std::shared_ptr<GlobalStiffnessTimeStepper>, boost::noncopyable>(
        "GlobalStiffnessTimeStepper")
        .add_property("safety", getSafety, setSafety)
        .add_property("interval", getInterval, setInterval);
    py::class_<NewtonIntegrator, py::bases<Engine>, std::shared_ptr<NewtonIntegrator>, boost::noncopyable>("NewtonIntegrator")
        .add_property("damping", getDamping, setDamping)
        .add_property("gravity", getGravity, setGravity);
    py::class_<PyRunner, py::bases<Engine>, std::shared_ptr<PyRunner>, boost::noncopyable>("PyRunner")
        .def_readwrite("command", &PyRunner::command)
        .add_property("iterPeriod", +[](PyRunner& r) { return r.iterPeriod; }, +[](PyRunner& r, long v) {
            if (v < 1) throw InputError("PyRunner.iterPeriod = " + str(v) + ": must be >= 1");
            r.iterPeriod = v;
        });
    py::class_<OedometerServo, py::bases<Engine>, std::shared_ptr<OedometerServo>, boost::noncopyable>("OedometerServo")
        .def_readwrite("topWall", &OedometerServo::topWall)
        .def_readwrite("bottomWall", &OedometerServo::bottomWall)
        .def_readwrite("leftWall", &OedometerServo::leftWall)
        .def_readwrite("rightWall", &OedometerServo::rightWall)
        .add_property("targetStress", +[](OedometerServo& o) { return o.targetStress; }, +[](OedometerServo& o, double v) {
            requireNonNegative("OedometerServo.targetStress", v);
            o.targetStress = v;
        })
        .add_property("maxVelocity", +[](OedometerServo& o) { return o.maxVelocity; }, +[](OedometerServo& o, double v) {
            requirePositive("OedometerServo.maxVelocity", v);
            o.maxVelocity = v;
        })
        .add_property("band", +[](OedometerServo& o) { return o.band; }, +[](OedometerServo& o, double v) {
            requireRange("OedometerServo.band", v, 1e-6, 10.0);
            o.band = v;
        })
        .add_property("deadband", +[](OedometerServo& o) { return o.deadband; }, +[](OedometerServo& o, double v) {
            requireRange("OedometerServo.deadband", v, 0.0, 1.0);
            o.deadband = v;
        })
        .add_property("stepGain", +[](OedometerServo& o) { return o.stepGain; }, +[](OedometerServo& o, double v) {
            requireRange("OedometerServo.stepGain", v, 0.0, 1.0);
            o.stepGain = v;
        })
        .def_readwrite("active", &OedometerServo::active)
        .def_readwrite("lateral", &OedometerServo::lateral)
        .def("verticalStress", &OedometerServo::verticalStress)
        .def("topStress", &OedometerServo::topStress)
        .def("bottomStress", &OedometerServo::bottomStress)
        .def("lateralStress", &OedometerServo::lateralStress)
        .def("leftStress", &OedometerServo::leftStress)
        .def("rightStress", &OedometerServo::rightStress)
        .def("width", &OedometerServo::width)
        .def("height", &OedometerServo::height);
    py::class_<StabilityGuard, py::bases<Engine>, std::shared_ptr<StabilityGuard>, boost::noncopyable>("StabilityGuard")
        .add_property("interval", getGuard<long, &StabilityGuard::interval>, setGuard<long, &StabilityGuard::interval>)
        .add_property("maxOverlap", getGuard<double, &StabilityGuard::maxOverlap>, setGuard<double, &StabilityGuard::maxOverlap>)
        .add_property("maxStepFraction", getGuard<double, &StabilityGuard::maxStepFraction>,
                      setGuard<double, &StabilityGuard::maxStepFraction>)
        .add_property("dtFactor", getGuard<double, &StabilityGuard::dtFactor>, setGuard<double, &StabilityGuard::dtFactor>)
        .add_property("energyGrowth", getGuard<double, &StabilityGuard::energyGrowth>,
                      setGuard<double, &StabilityGuard::energyGrowth>)
        .def("check", &StabilityGuard::check);
    py::class_<InteractionLoop, py::bases<Engine>, std::shared_ptr<InteractionLoop>, boost::noncopyable>("InteractionLoop", py::no_init)
        .def("__init__", py::make_constructor(makeLoop))
        .def("checkDispatch", &InteractionLoop::checkDispatch);

    py::class_<Functor>("Functor", py::no_init).add_property("name", &Functor::name);
#define RF_FUNCTOR(N) py::class_<FunctorTag<FunctorKind::N>, py::bases<Functor>>(#N);
    RF_FUNCTOR(Ig2_Disk_Disk_ScGeom2D)
    RF_FUNCTOR(Ig2_Wall_Disk_ScGeom2D)
    RF_FUNCTOR(Ip2_FrictMat_FrictMat_FrictPhys)
    RF_FUNCTOR(Law2_ScGeom2D_FrictPhys_CundallStrack)
    RF_FUNCTOR(Ip2_BondedClumpMat_BondedClumpMat_BondedClumpPhys)
    RF_FUNCTOR(Law2_ScGeom2D_BondedClumpPhys_ParallelBond)
#undef RF_FUNCTOR

    py::class_<Scene, std::shared_ptr<Scene>, boost::noncopyable>("Scene")
        .def("addMaterial", &Scene::addMaterial)
        .def("setMaterial", &Scene::setMaterial, (py::arg("id"), py::arg("material"), py::arg("keepContactForces") = false))
        .def("material", &Scene::material, py::return_value_policy<py::copy_const_reference>())
        .def("addDisk", addDisk)
        .def("addClump", addClump)
        .def("_addBodies", addBodies)
        .def("addWall", addWall)
        .def("setBodyVelocity", setBodyVelocity)
        .def("setBodyBlocked", &Scene::setBodyBlocked)
        .def("setBodyGrain", &Scene::setBodyGrain)
        .def("setWallVelocity", setWallVelocity)
        .def("setWallPoint", setWallPoint)
        .def("wallForce", wallForce)
        .def("wallPoint", wallPoint)
        .def("wallNormal", wallNormal)
        .def("wallVelocity", wallVelocity)
        .def("wallMaterial", wallMaterial)
        .def("bodyMembers", bodyMembers)
        .def("diskBody", diskBody)
        .def("_diskArray", diskArray)
        .def("_bodyArray", bodyArray)
        .def("_contactTable", contactTable)
        .def("_wallContactTable", wallContactTable)
        .def("energy", energyDict)
        .def("resetEnergy", resetEnergy)
        .def_readwrite("trackEnergy", &Scene::trackEnergy)
        .add_property("nDisks", +[](Scene& s) { return s.disks.size(); })
        .add_property("nBodies", +[](Scene& s) { return s.bodies.size(); })
        .add_property("nWalls", +[](Scene& s) { return s.walls.size(); })
        .add_property("nMaterials", +[](Scene& s) { return s.materials.size(); })
        .add_property("nPairs", +[](Scene& s) { return s.contacts.size() + s.wallContacts.size(); })
        .add_property("rebuilds", +[](Scene& s) { return s.grid.rebuilds; })
        .add_property("dt", &Scene::dt, &Scene::setDt)
        .add_property("densityScaling", &Scene::densityScaling, &Scene::setDensityScaling)
        .def("setDtUnchecked", &Scene::setDtUnchecked)
        .def("criticalDt", &Scene::criticalDt)
        .def_readwrite("time", &Scene::time)
        .def_readwrite("iter", &Scene::iter)
        .add_property("engines", getEngines, setEngines)
        .def("run", run)
        .def("step", stepOnce)
        .def("setWallLateral", &Scene::setWallLateral)
        .def("wallLateral", +[](Scene& s, int w) { s.checkWall(w); return s.walls[w].lateral; })
        .def("setGrains", setGrains)
        .def("setFreeDiskRadius", &Scene::setFreeDiskRadius)
        .def("unbalancedForce", &Scene::unbalancedForce)
        .def("coordinationNumber", &Scene::coordinationNumber)
        .def("_setBondState", +[](Scene& s, py::object fn, py::object fs, py::object m, py::object intact, py::object dmg) {
            const auto a = doubles(fn, "fn"), b = doubles(fs, "fs"), c = doubles(m, "moment"), d = doubles(intact, "intact"),
                       e = doubles(dmg, "damage");
            for (const auto* v : {&a, &b, &c, &d, &e})
                if (v->size() != s.bonds.size())
                    throw InputError("bond state: " + str(v->size()) + " values for " + str(s.bonds.size()) + " bonds");
            for (std::size_t i = 0; i < s.bonds.size(); ++i) {
                requireFinite("bond fn", a[i]);
                requireFinite("bond fs", b[i]);
                requireFinite("bond moment", c[i]);
                requireRange("bond damage", e[i], 0.0, 1.0);
                if (d[i] != 0.0 && d[i] != 1.0) throw InputError("bond intact = " + str(d[i]) + ": must be 0 or 1");
            }
            for (std::size_t i = 0; i < s.bonds.size(); ++i) {
                auto& k = s.bonds[i];
                k.fn = a[i];
                k.fs = b[i];
                k.moment = c[i];
                k.intact = std::uint8_t(d[i]);
                k.damage = e[i];
            }
        })
        .def("bondGrains", &Scene::bondGrains, (py::arg("tolerance") = 0.01))
        .def("addBond", &Scene::addBond)
        .def("_addBonds", +[](Scene& s, py::object a, py::object b) {
            const auto va = doubles(a, "a"), vb = doubles(b, "b");
            if (va.size() != vb.size()) throw InputError("addBonds: a and b must have equal lengths");
            std::vector<std::pair<int, int>> pairs;
            for (std::size_t i = 0; i < va.size(); ++i) pairs.emplace_back(int(va[i]), int(vb[i]));
            s.addBonds(pairs);
        })
        .def("setBondProperties", &Scene::setBondProperties,
             (py::arg("kn") = -1.0, py::arg("ks") = -1.0, py::arg("tensile") = -1.0, py::arg("shear") = -1.0))
        .def("_bondTable", bondTable)
        .def("_breakTable", breakTable)
        .def("_fragmentLabels", fragmentLabels)
        .add_property("nBonds", +[](Scene& s) { return s.bonds.size(); })
        .add_property("nIntactBonds", &Scene::intactBonds)
        .add_property("nBrokenBonds", +[](Scene& s) { return long(s.bonds.size()) - s.intactBonds(); })
        .add_property("suction", &Scene::suction, &Scene::setSuction)
        .def("setSuction", &Scene::setSuction)
        .def("setSuctionMap", &Scene::setSuctionMap)
        .def("clearSuctionMap", &Scene::clearSuctionMap)
        .add_property("hasSuctionMap", +[](Scene& s) { return s.hasSuctionMap; })
        .def("suctionLog", suctionLog)
        .add_property("effects", getEffects)
        .def("setEffects", &Scene::setEffects)
        .def("advanceLabTime", &Scene::advanceLabTime)
        .def("_saveCheckpoint", saveCheckpoint)
        .def("_restoreCheckpoint", restoreCheckpoint)
        .def("checkStability", checkStability)
        .def_readwrite("labTime", &Scene::labTime)
        .def_readwrite("stage", &Scene::stage);
}
