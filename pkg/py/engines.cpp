// Bindings of the engines and the interaction functors. Engine attributes are checked when set,
// so a bad value fails at the line that sets it.
#include <cmath>
#include "../core/Engines.hpp"
#include "../dem/InteractionLoop.hpp"
#include "../dem/NewtonIntegrator.hpp"
#include "../dem/StabilityGuard.hpp"
#include "../protocol/OedometerServo.hpp"
#include "bindings.hpp"

namespace rockfill::bindings {

namespace {
// ------------------------------------------------------------------ functors
struct Functor {
    FunctorKind kind;
    explicit Functor(FunctorKind k) : kind(k) {}
    std::string name() const { return functorName(kind); }
};
template <FunctorKind K>
struct FunctorTag : Functor {
    FunctorTag() : Functor(K) {}
};
template <FunctorKind K>
void exportFunctor() {
    py::class_<FunctorTag<K>, py::bases<Functor>>(functorName(K));
}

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

// ------------------------------------------------------------------ PyRunner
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

// ------------------------------------------------------------------ checked settings
py::tuple getGravity(NewtonIntegrator& n) { return py::make_tuple(n.gravity.x, n.gravity.y); }
void setGravity(NewtonIntegrator& n, py::object g) {
    const double gx = py::extract<double>(g[0]), gy = py::extract<double>(g[1]);
    requireFinite("NewtonIntegrator.gravity x", gx);
    requireFinite("NewtonIntegrator.gravity y", gy);
    n.gravity = Vec2(gx, gy);
}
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
}  // namespace

void exportEngines() {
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
    py::class_<OedometerServo, py::bases<Engine>, std::shared_ptr<OedometerServo>, boost::noncopyable> servo("OedometerServo");
    servo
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
        .def_readwrite("lateral", &OedometerServo::lateral);
    using O = OedometerServo;
    defMethods<double (O::*)(const Scene&) const>(servo, {
        {"verticalStress", &O::verticalStress}, {"topStress", &O::topStress}, {"bottomStress", &O::bottomStress},
        {"lateralStress", &O::lateralStress}, {"leftStress", &O::leftStress}, {"rightStress", &O::rightStress},
        {"width", &O::width}, {"height", &O::height}});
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
    exportFunctor<FunctorKind::Ig2_Disk_Disk_ScGeom2D>();
    exportFunctor<FunctorKind::Ig2_Wall_Disk_ScGeom2D>();
    exportFunctor<FunctorKind::Ip2_FrictMat_FrictMat_FrictPhys>();
    exportFunctor<FunctorKind::Law2_ScGeom2D_FrictPhys_CundallStrack>();
    exportFunctor<FunctorKind::Ip2_BondedClumpMat_BondedClumpMat_BondedClumpPhys>();
    exportFunctor<FunctorKind::Law2_ScGeom2D_BondedClumpPhys_ParallelBond>();
}

}  // namespace rockfill::bindings
