#include "Effects.hpp"
#include <algorithm>
#include "../core/Error.hpp"

namespace rockfill {

namespace {
// E2 sub-steps: D grows by at most 0.01 and the rate changes by about 5 % at most in one
// sub-step, so one long increment follows the accelerating growth (failure time within ~0.1 %
// of the integral for any n, docs/effects/E2-stress-corrosion.md).
constexpr double kMaxDamageStep = 0.01;
constexpr double kMaxRateChange = 0.05;
}  // namespace

CorrosionOutcome corrodeBond(const EffectParams& p, double r0, double psi, double damage, double dtLab) {
    const double failure = 1.0 - r0;  // the damage at which r = r0 / (1 - D) reaches 1
    if (damage >= failure) return {damage, 0.0};
    double D = damage, left = dtLab;
    while (left > 0.0) {
        const double r = r0 / (1.0 - D);
        const double g0 = corrosionDamageRate(p, r, psi);
        if (g0 <= 0.0) break;  // at or below the threshold: D stays as it is at constant stress
        // d ln(rate) / dD = n r / ((r - r_th)(1 - D)) bounds the sub-step's relative rate change.
        const double dlnRate = p.corrosionExponent * r / ((r - p.corrosionThreshold) * (1.0 - D));
        const double h = std::min(left, std::min(kMaxDamageStep, kMaxRateChange / dlnRate) / g0);
        // Midpoint rule (explicit); the midpoint is kept below failure, where r stays finite.
        const double g = corrosionDamageRate(p, r0 / (1.0 - std::min(D + 0.5 * h * g0, failure)), psi);
        if (D + h * g >= failure) return {failure, dtLab - left + (failure - D) / g};
        D += h * g;
        left -= h;
    }
    return {D, -1.0};
}

void EffectParams::validate() const {
    if (!(std::isfinite(weakeningLoss) && weakeningLoss >= 0.0 && weakeningLoss < 1.0))
        throw InputError("E1 weakeningLoss = " + str(weakeningLoss) + ": allowed range is [0, 1)");
    requirePositive("E1 weakeningSuction", weakeningSuction);
    requireNonNegative("E2 corrosionRate", corrosionRate);
    requireRange("E2 corrosionExponent", corrosionExponent, 1.0, 200.0);
    if (!(std::isfinite(corrosionThreshold) && corrosionThreshold >= 0.0 && corrosionThreshold < 1.0))
        throw InputError("E2 corrosionThreshold = " + str(corrosionThreshold) + ": allowed range is [0, 1)");
    requirePositive("E2 corrosionSuction", corrosionSuction);
    requireNonNegative("E3 weibullModulus", weibullModulus);
    requirePositive("E3 weibullSize", weibullSize);
    requireNonNegative("E4 sideWallFriction", sideWallFriction);
    requireNonNegative("E5 rollingCoefficient", rollingCoefficient);
    requirePositive("E5 rollingStiffness", rollingStiffness);
}

}  // namespace rockfill
