#include "Effects.hpp"
#include "../core/Error.hpp"

namespace rockfill {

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
