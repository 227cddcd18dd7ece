// Materials: per-body properties, PFC style (stiffness per body in N/m, combined in series at a
// contact). A material table lives in the Scene; bodies and walls refer to it by index.
#pragma once
#include <string>
#include "Error.hpp"

namespace rockfill {

enum class MaterialType { FrictMat = 0 };

inline const char* materialTypeName(MaterialType t) {
    switch (t) {
        case MaterialType::FrictMat: return "FrictMat";
    }
    return "?";
}

// Linear frictional material (SPEC 3.1). density in kg/m^3 (disks of unit thickness),
// kn, ks in N/m, mu the Coulomb coefficient.
struct FrictMat {
    MaterialType type = MaterialType::FrictMat;
    double density = 2650.0;
    double kn = 1e8;
    double ks = 1e8;
    double mu = 0.5;

    void validate() const {
        requirePositive("FrictMat.density", density);
        requirePositive("FrictMat.kn", kn);
        requireNonNegative("FrictMat.ks", ks);
        requireNonNegative("FrictMat.mu", mu);
    }
};

}  // namespace rockfill
