// The candidate unmodelled effects (docs/effects/), all off by default (a zero strength is off).
// Small pure kernels; the scene applies them. Equations, units and sources: docs/effects.md.
#pragma once
#include <cmath>
#include <cstdint>

namespace rockfill {

struct EffectParams {
    // E1 water weakening: strengths times 1 - loss * exp(-psi / suctionScale).
    double weakeningLoss = 0.0;            // [-], in [0, 1)
    double weakeningSuction = 10e6;        // [Pa], > 0
    // E2 stress corrosion (Charles-type subcritical growth):
    //   dD/dt_lab = rate exp(-psi/suctionScale) <(r - r_th)/(1 - r_th)>^n,
    //   r = max(sigma_max / ((1 - D) sigma_eff), tau_max / ((1 - D) tau_eff)),
    // the stress over the damaged strength, so the growth accelerates as D grows; both strengths
    // are (1 - D) times their E3, E1 values. docs/effects/E2-stress-corrosion.md.
    double corrosionRate = 0.0;            // [1/s], >= 0
    double corrosionExponent = 10.0;       // n [-], >= 1
    double corrosionThreshold = 0.3;       // r_th [-], in [0, 1)
    double corrosionSuction = 10e6;        // [Pa], > 0
    // E3 Weibull grain strength: factor (d/d0)^(-2/m) W, W ~ Weibull(m, 1), per grain.
    double weibullModulus = 0.0;           // m [-], 0 = off, else > 0
    double weibullSize = 0.02;             // d0 [m], > 0
    std::uint64_t weibullSeed = 0;
    // E4 side-wall friction: contacts with walls marked lateral use this mu.
    double sideWallFriction = 0.0;         // [-], >= 0
    // E5 rolling resistance: |Mr| <= eta r_eff Fn, kr = beta ks r_eff^2.
    double rollingCoefficient = 0.0;       // eta [-], >= 0
    double rollingStiffness = 1.0;         // beta [-], > 0

    void validate() const;
    bool e1() const { return weakeningLoss > 0.0; }
    bool e2() const { return corrosionRate > 0.0; }
    bool e3() const { return weibullModulus > 0.0; }
    bool e4() const { return sideWallFriction > 0.0; }
    bool e5() const { return rollingCoefficient > 0.0; }
};

// E1: strength factor at suction psi.
inline double waterWeakeningFactor(const EffectParams& p, double psi) {
    return p.e1() ? 1.0 - p.weakeningLoss * std::exp(-psi / p.weakeningSuction) : 1.0;
}

// E2: damage rate [1/s] at stress ratio r (peak stress over damaged strength, the larger of
// tension and shear) and suction psi.
inline double corrosionDamageRate(const EffectParams& p, double r, double psi) {
    if (!p.e2() || r <= p.corrosionThreshold) return 0.0;
    const double x = (r - p.corrosionThreshold) / (1.0 - p.corrosionThreshold);
    return p.corrosionRate * std::exp(-psi / p.corrosionSuction) * std::pow(x, p.corrosionExponent);
}

// E2 over one lab-time increment at constant stresses (the mechanics re-equilibrate between
// increments). r0 = max(sigma_max / sigma_eff, tau_max / tau_eff) is the undamaged ratio, so
// r = r0 / (1 - D) and the bond fails when D reaches 1 - r0 (r = 1).
struct CorrosionOutcome {
    double damage;       // D at the end of the increment, or at failure
    double failedAfter;  // lab time from the start of the increment to failure [s]; < 0: intact
};
CorrosionOutcome corrodeBond(const EffectParams& p, double r0, double psi, double damage, double dtLab);

// E3: a reproducible uniform number in (0, 1) for (seed, grain): splitmix64 of both, so a
// grain's strength does not depend on the order in which grains are visited.
inline double grainUniform(std::uint64_t seed, std::uint64_t grain) {
    std::uint64_t z = seed * 0x9E3779B97F4A7C15ull + grain + 0x632BE59BD9B4E019ull;
    for (int i = 0; i < 2; ++i) {
        z += 0x9E3779B97F4A7C15ull;
        z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
        z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
        z ^= z >> 31;
    }
    return (double(z >> 11) + 0.5) * (1.0 / 9007199254740992.0);
}

// E3: strength factor of a grain of equivalent diameter d. The 2D size effect: the stressed
// "volume" of a unit-thickness grain scales with d^2, so the Weibull scaling exponent is 2/m.
inline double weibullStrengthFactor(const EffectParams& p, std::uint64_t grain, double d) {
    if (!p.e3()) return 1.0;
    const double u = grainUniform(p.weibullSeed, grain);
    const double w = std::pow(-std::log1p(-u), 1.0 / p.weibullModulus);
    return std::pow(d / p.weibullSize, -2.0 / p.weibullModulus) * w;
}

// E5: rolling moment update, elastic-perfectly plastic; returns the new moment and adds the
// plastic dissipation to `dissipated`.
inline double rollingMoment(double prev, double kr, double limit, double dTheta, double& dissipated) {
    double m = prev - kr * dTheta;
    if (std::fabs(m) > limit) {
        const double capped = (m > 0 ? 1.0 : -1.0) * limit;
        if (kr > 0.0) dissipated += std::fabs(capped * (m - capped) / kr);
        m = capped;
    }
    return m;
}

}  // namespace rockfill
