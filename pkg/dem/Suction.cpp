#include "Suction.hpp"
#include <cmath>
#include "../core/Error.hpp"

namespace rockfill {

namespace {
double rtOverM(double T) { return kWaterDensity * kGasConstant * T / kWaterMolarMass; }
double logSuction(double psi) { return std::log1p(psi / kAtmosphere); }
}  // namespace

double kelvinSuction(double rh, double T) {
    if (!(std::isfinite(rh) && rh > 0.0 && rh <= 1.0))
        throw InputError("relative humidity = " + str(rh) + ": allowed range is (0, 1] (a fraction, not %)");
    requirePositive("temperature [K]", T);
    return -rtOverM(T) * std::log(rh) + 0.0;  // + 0.0: RH = 1 gives +0, not -0
}

double relativeHumidityFromSuction(double psi, double T) {
    requireNonNegative("suction [Pa]", psi);
    requirePositive("temperature [K]", T);
    return std::exp(-psi / rtOverM(T));
}

SuctionStiffnessMap SuctionStiffnessMap::table(const std::vector<double>& psi, const std::vector<double>& k) {
    SuctionStiffnessMap m;
    m.kind = Kind::Table;
    m.psi = psi;
    m.k = k;
    m.validate();
    return m;
}

SuctionStiffnessMap SuctionStiffnessMap::parametric(double kSat, double kRef, double psiRef, double beta) {
    SuctionStiffnessMap m;
    m.kind = Kind::Parametric;
    m.kSat = kSat;
    m.kRef = kRef;
    m.psiRef = psiRef;
    m.beta = beta;
    m.validate();
    return m;
}

SuctionStiffnessMap SuctionStiffnessMap::study() {
    return table({0.0, kelvinSuction(0.75), kelvinSuction(0.50)}, {1.1e8, 1.0e8, 0.95e8});
}

void SuctionStiffnessMap::validate() const {
    if (kind == Kind::Parametric) {
        requirePositive("suction map kSat", kSat);
        requirePositive("suction map kRef", kRef);
        requirePositive("suction map psiRef", psiRef);
        requirePositive("suction map beta", beta);
        return;
    }
    if (psi.size() != k.size())
        throw InputError("suction map: " + str(psi.size()) + " suctions but " + str(k.size()) + " stiffnesses");
    if (psi.size() < 2) throw InputError("suction map: " + str(psi.size()) + " points given; at least 2 needed");
    for (std::size_t i = 0; i < psi.size(); ++i) {
        requireNonNegative(("suction map psi[" + str(i) + "]").c_str(), psi[i]);
        requirePositive(("suction map k[" + str(i) + "]").c_str(), k[i]);
        if (i > 0 && !(psi[i] > psi[i - 1]))
            throw InputError("suction map psi[" + str(i) + "] = " + str(psi[i]) + ": suctions must increase strictly (previous " +
                             str(psi[i - 1]) + ")");
    }
    const double s0 = k[1] - k[0];
    for (std::size_t i = 1; i < k.size(); ++i) {
        const double d = k[i] - k[i - 1];
        if (!(d * s0 > 0.0))
            throw InputError("suction map k[" + str(i) + "] = " + str(k[i]) +
                             ": the stiffness must be strictly monotone in suction (all increasing or all decreasing)");
    }
}

double SuctionStiffnessMap::operator()(double p) const {
    requireNonNegative("suction [Pa]", p);
    const double x = logSuction(p);
    if (kind == Kind::Parametric) return kSat + (kRef - kSat) * std::pow(x / logSuction(psiRef), beta);
    const std::size_t n = psi.size();
    if (p < psi.front() || p > psi.back())
        throw InputError("suction = " + str(p) + " Pa: the stiffness map is defined on [" + str(psi.front()) + ", " +
                         str(psi.back()) + "] Pa only");
    std::vector<double> X(n), h(n - 1), d(n - 1), m(n);
    for (std::size_t i = 0; i < n; ++i) X[i] = logSuction(psi[i]);
    for (std::size_t i = 0; i + 1 < n; ++i) {
        h[i] = X[i + 1] - X[i];
        d[i] = (k[i + 1] - k[i]) / h[i];
    }
    // Fritsch-Carlson slopes: weighted harmonic mean inside, one-sided three-point at the ends
    // (limited so the interpolant stays monotone).
    if (n == 2) {
        m[0] = m[1] = d[0];
    } else {
        for (std::size_t i = 1; i + 1 < n; ++i) {
            const double w1 = 2 * h[i] + h[i - 1], w2 = h[i] + 2 * h[i - 1];
            m[i] = (d[i - 1] * d[i] > 0) ? (w1 + w2) / (w1 / d[i - 1] + w2 / d[i]) : 0.0;
        }
        auto end = [](double h0, double h1, double d0, double d1) {
            double s = ((2 * h0 + h1) * d0 - h0 * d1) / (h0 + h1);
            if (s * d0 <= 0) s = 0;
            else if (d0 * d1 < 0 && std::fabs(s) > std::fabs(3 * d0)) s = 3 * d0;
            return s;
        };
        m[0] = end(h[0], h[1], d[0], d[1]);
        m[n - 1] = end(h[n - 2], h[n - 3], d[n - 2], d[n - 3]);
    }
    std::size_t i = 0;
    while (i + 2 < n && x > X[i + 1]) ++i;
    const double t = (x - X[i]) / h[i], t2 = t * t, t3 = t2 * t;
    return (2 * t3 - 3 * t2 + 1) * k[i] + (t3 - 2 * t2 + t) * h[i] * m[i] + (-2 * t3 + 3 * t2) * k[i + 1] +
           (t3 - t2) * h[i] * m[i + 1];
}

}  // namespace rockfill
