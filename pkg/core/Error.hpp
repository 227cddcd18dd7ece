// Errors raised for bad input. Each message names the parameter, its value and what is allowed;
// the Python binding turns them into ValueError / IndexError.
#pragma once
#include <cmath>
#include <sstream>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace rockfill {

struct InputError : std::invalid_argument {
    using std::invalid_argument::invalid_argument;
};
struct IndexError : std::out_of_range {
    using std::out_of_range::out_of_range;
};
// Raised when the simulation itself goes wrong (dt above critical mid-run, NaN state).
struct SimulationError : std::runtime_error {
    using std::runtime_error::runtime_error;
};
// A run going numerically wrong (StabilityGuard.hpp, and a time step found above critical at a
// rebuild of the pair list): the step, the criterion and the bodies involved.
struct StabilityError : SimulationError {
    StabilityError(const std::string& message, long iter_, std::string criterion_, std::vector<int> bodies_,
                   std::vector<int> disks_)
        : SimulationError(message), iter(iter_), criterion(std::move(criterion_)), bodies(std::move(bodies_)),
          disks(std::move(disks_)) {}
    long iter;
    std::string criterion;           // "non-finite", "time step", "speed", "overlap", "energy"
    std::vector<int> bodies, disks;  // the ones named in the message
};

template <class T>
std::string str(const T& v) {
    std::ostringstream o;
    o.precision(17);
    o << v;
    return o.str();
}

inline void requireFinite(const char* name, double v) {
    if (!std::isfinite(v)) throw InputError(std::string(name) + " = " + str(v) + ": must be a finite number");
}
inline void requirePositive(const char* name, double v) {
    if (!(std::isfinite(v) && v > 0.0))
        throw InputError(std::string(name) + " = " + str(v) + ": must be finite and > 0");
}
inline void requireNonNegative(const char* name, double v) {
    if (!(std::isfinite(v) && v >= 0.0))
        throw InputError(std::string(name) + " = " + str(v) + ": must be finite and >= 0");
}
inline void requireRange(const char* name, double v, double lo, double hi) {
    if (!(std::isfinite(v) && v >= lo && v <= hi))
        throw InputError(std::string(name) + " = " + str(v) + ": allowed range is [" + str(lo) + ", " + str(hi) + "]");
}

}  // namespace rockfill
