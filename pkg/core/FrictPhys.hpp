// Contact physics of the linear frictional law: stiffnesses already combined for the pair. Every
// contact record stores one (the critical step reads it); pkg/dem's Ip2 functors make them.
#pragma once

namespace rockfill {

struct FrictPhys {
    double kn = 0.0;  // N/m
    double ks = 0.0;  // N/m
    double mu = 0.0;  // Coulomb coefficient
};

}  // namespace rockfill
