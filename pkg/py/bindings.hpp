// Shared by the binding files (Boost.Python, as YADE). Only plumbing: conversions, the GIL.
// Bulk data crosses as raw float64 buffers that the Python package turns into numpy arrays,
// so no Python loop over bodies is ever needed.
#pragma once
#include <Python.h>
#include <boost/python.hpp>
#include <cstring>
#include <initializer_list>
#include <memory>
#include <string>
#include <utility>
#include <vector>
#include "../core/Error.hpp"
#include "../core/Scene.hpp"

namespace rockfill::bindings {

namespace py = boost::python;

using SceneClass = py::class_<Scene, std::shared_ptr<Scene>, boost::noncopyable>;

// One per binding file, called by the module entry (module.cpp).
void exportMaterials();
void exportEngines();
SceneClass exportScene();
void exportTables(SceneClass& scene);

// ------------------------------------------------------------------ lists of fields
// A class with many plain fields of one type is bound from a list of (name, member) pairs, not a
// chain of .def_readwrite; the same for methods of one signature.
template <class Member, class Class>
void defReadWrite(Class& c, std::initializer_list<std::pair<const char*, Member>> fields) {
    for (const auto& f : fields) c.def_readwrite(f.first, f.second);
}
template <class Method, class Class>
void defMethods(Class& c, std::initializer_list<std::pair<const char*, Method>> methods) {
    for (const auto& m : methods) c.def(m.first, m.second);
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
inline std::vector<double> doubles(py::object o, const char* name) {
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

inline py::object rawBytes(const char* data, std::size_t n) {
    PyObject* b = PyBytes_FromStringAndSize(data, Py_ssize_t(n));
    if (!b) py::throw_error_already_set();
    return py::object(py::handle<>(b));
}
inline py::object rawBytes(const std::string& s) { return rawBytes(s.data(), s.size()); }
inline py::object bytesOf(const std::vector<double>& v) {
    return rawBytes(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(double));
}
template <class T>
py::object bytesOfNumbers(const std::vector<T>& v) {  // ints and flags as float64
    return bytesOf(std::vector<double>(v.begin(), v.end()));
}
inline py::object bytesOfNumbers(const std::vector<double>& v) { return bytesOf(v); }

inline std::string bytesArg(py::object o, const char* name) {
    char* p = nullptr;
    Py_ssize_t n = 0;
    if (!PyBytes_Check(o.ptr()) || PyBytes_AsStringAndSize(o.ptr(), &p, &n) != 0)
        throw InputError(std::string(name) + ": expected bytes");
    return std::string(p, std::size_t(n));
}

}  // namespace rockfill::bindings
