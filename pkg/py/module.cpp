// The module _rockfill: error translation, threads, and the binding files by area (materials,
// engines, the scene and its tables; bindings.hpp).
#include <string>
#ifdef _OPENMP
#include <omp.h>
#endif
#include "bindings.hpp"

using namespace rockfill;
using namespace rockfill::bindings;

namespace {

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

    exportMaterials();
    exportEngines();
    SceneClass scene = exportScene();
    exportTables(scene);
}
