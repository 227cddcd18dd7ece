// Contact physics of the linear frictional law: stiffnesses already combined for the pair.
#pragma once

namespace rockfill {

struct FrictPhys {
    double kn = 0.0;  // N/m
    double ks = 0.0;  // N/m
    double mu = 0.0;  // Coulomb coefficient
};

}  // namespace rockfill
