// Suction (docs/suction.md): total suction from relative humidity by Kelvin's law, and the bond
// stiffness as a function of suction (the study's three points, or a parametric form).
#pragma once
#include <array>
#include <vector>

namespace rockfill {

constexpr double kWaterDensity = 998.2;        // kg/m^3 (20 C; the law's constant)
constexpr double kGasConstant = 8.314462618;   // J/(mol K)
constexpr double kWaterMolarMass = 0.018015268;  // kg/mol
constexpr double kAtmosphere = 101325.0;       // Pa

// psi = -(rho_w R T / M_w) ln(RH); RH in (0, 1], T in K (> 0). Returns Pa (>= 0).
double kelvinSuction(double relativeHumidity, double temperature = 293.15);
double relativeHumidityFromSuction(double suction, double temperature = 293.15);

// Bond normal stiffness kn_bar [Pa/m] against total suction psi [Pa].
//  - Table: points (psi_i, k_i), psi strictly increasing from >= 0, k strictly monotone;
//    monotone piecewise-cubic (Fritsch-Carlson) interpolation in x = ln(1 + psi/p_atm); defined
//    only on [psi_0, psi_last]: outside it is an error, not an extrapolation.
//  - Parametric: k(psi) = kSat + (kRef - kSat) * (x(psi) / x(psiRef))^beta, defined for psi >= 0.
struct SuctionStiffnessMap {
    enum class Kind { Table, Parametric };
    Kind kind = Kind::Table;
    std::vector<double> psi, k;
    double kSat = 0.0, kRef = 0.0, psiRef = 1e6, beta = 1.0;

    static SuctionStiffnessMap table(const std::vector<double>& psi, const std::vector<double>& k);
    static SuctionStiffnessMap parametric(double kSat, double kRef, double psiRef, double beta);
    // The study's default: DU50.3 (flooded, psi = 0) 1.1e8, DU50.2 (RH 75 %) 1.0e8,
    // DU50.1 (RH 50 %) 0.95e8 (Tables 2-3; units read as Pa/m, docs/suction.md).
    static SuctionStiffnessMap study();
    void validate() const;
    double operator()(double psi) const;  // throws InputError outside the domain
};

// One change of suction (flooding, wetting, drying), logged.
struct SuctionChange {
    long iter;
    double time, labTime;
    int stage;
    double before, after;        // Pa
    double bondKn;               // stiffness given to the bonds, Pa/m (0: map not used)

    // Keys of a row of the suction log (_rockfill.SUCTION_CHANGE_COLUMNS), the fields in this order.
    static constexpr std::array<const char*, 7> tableColumns{"iter", "time", "labTime", "stage", "before", "after", "bondKn"};
};

}  // namespace rockfill
