// Materials: per-body properties, PFC style (contact stiffness per body in N/m, combined in
// series at a contact). A material table lives in the Scene; disks and walls refer to it by
// index. One record serves both material types; the bond block is used by BondedClumpMat only.
#pragma once
#include <string>
#include "Error.hpp"

namespace rockfill {

enum class MaterialType { FrictMat = 0, BondedClumpMat = 1 };

inline const char* materialTypeName(MaterialType t) {
    switch (t) {
        case MaterialType::FrictMat: return "FrictMat";
        case MaterialType::BondedClumpMat: return "BondedClumpMat";
    }
    return "?";
}

// Parallel-bond properties (Potyondy & Cundall 2004) (docs/parallel-bond.md).
struct BondParams {
    double kn = 1e8;                // normal stiffness, stress per displacement [Pa/m]
    double ks = 1e8;                // shear stiffness [Pa/m]
    double tensile = 1e9;           // tensile strength sigma_c [Pa]
    double shear = 1e9;             // shear strength tau_c [Pa]
    double radiusMultiplier = 0.5;  // lambda: bond radius R = lambda * min(rA, rB)
};

struct Material {
    MaterialType type = MaterialType::FrictMat;
    double density = 2650.0;   // kg/m^3 (disks of unit thickness)
    double kn = 1e8;           // N/m
    double ks = 1e8;           // N/m
    double mu = 0.5;           // Coulomb coefficient
    BondParams bond;

    std::string field(const char* f) const { return std::string(materialTypeName(type)) + "." + f; }
    void validate() const {
        requirePositive(field("density").c_str(), density);
        requirePositive(field("kn").c_str(), kn);
        requireNonNegative(field("ks").c_str(), ks);
        requireNonNegative(field("mu").c_str(), mu);
        if (type == MaterialType::BondedClumpMat) {
            requirePositive(field("bondKn").c_str(), bond.kn);
            requireNonNegative(field("bondKs").c_str(), bond.ks);
            requirePositive(field("bondTensile").c_str(), bond.tensile);
            requirePositive(field("bondShear").c_str(), bond.shear);
            requirePositive(field("radiusMultiplier").c_str(), bond.radiusMultiplier);
        }
    }
};

}  // namespace rockfill
