// Physics functor: two Material bodies (or a Material body and a Material wall) make FrictPhys.
// Stiffnesses in series, as the PFC linear model: k = kA kB / (kA + kB); mu = min(muA, muB).
#pragma once
#include "../core/FrictPhys.hpp"
#include "../core/Material.hpp"

namespace rockfill {

struct Ip2_FrictMat_FrictMat_FrictPhys {
    static inline double series(double a, double b) { return (a + b > 0.0) ? a * b / (a + b) : 0.0; }
    static inline FrictPhys go(const Material& a, const Material& b) {
        FrictPhys p;
        p.kn = series(a.kn, b.kn);
        p.ks = series(a.ks, b.ks);
        p.mu = a.mu < b.mu ? a.mu : b.mu;
        return p;
    }
};

}  // namespace rockfill
