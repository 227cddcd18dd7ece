// Bindings of the material and model parameters: materials, the candidate effects, suction maps.
#include <cstdint>
#include "../core/Material.hpp"
#include "../dem/Effects.hpp"
#include "../dem/Suction.hpp"
#include "bindings.hpp"

namespace rockfill::bindings {

namespace {
SuctionStiffnessMap mapTable(py::list psi, py::list k) {
    std::vector<double> p, q;
    for (long i = 0; i < py::len(psi); ++i) p.push_back(py::extract<double>(psi[i]));
    for (long i = 0; i < py::len(k); ++i) q.push_back(py::extract<double>(k[i]));
    return SuctionStiffnessMap::table(p, q);
}
py::list mapPoints(SuctionStiffnessMap& m, bool suctions) {
    py::list l;
    for (double v : suctions ? m.psi : m.k) l.append(v);
    return l;
}
}  // namespace

void exportMaterials() {
    py::enum_<MaterialType>("MaterialType")
        .value("FrictMat", MaterialType::FrictMat)
        .value("BondedClumpMat", MaterialType::BondedClumpMat);
    py::class_<Material> material("Material");
    defReadWrite<double Material::*>(material, {{"density", &Material::density}, {"kn", &Material::kn},
                                                {"ks", &Material::ks}, {"mu", &Material::mu}});
    material.def_readwrite("type", &Material::type)
        .add_property("bondKn", +[](Material& m) { return m.bond.kn; }, +[](Material& m, double v) { m.bond.kn = v; })
        .add_property("bondKs", +[](Material& m) { return m.bond.ks; }, +[](Material& m, double v) { m.bond.ks = v; })
        .add_property("bondTensile", +[](Material& m) { return m.bond.tensile; }, +[](Material& m, double v) { m.bond.tensile = v; })
        .add_property("bondShear", +[](Material& m) { return m.bond.shear; }, +[](Material& m, double v) { m.bond.shear = v; })
        .add_property("radiusMultiplier", +[](Material& m) { return m.bond.radiusMultiplier; },
                      +[](Material& m, double v) { m.bond.radiusMultiplier = v; })
        .def("validate", &Material::validate);

    py::class_<EffectParams> effects("EffectParams");
    using E = EffectParams;
    defReadWrite<double E::*>(effects, {
        {"weakeningLoss", &E::weakeningLoss}, {"weakeningSuction", &E::weakeningSuction},
        {"corrosionRate", &E::corrosionRate}, {"corrosionExponent", &E::corrosionExponent},
        {"corrosionThreshold", &E::corrosionThreshold}, {"corrosionSuction", &E::corrosionSuction},
        {"weibullModulus", &E::weibullModulus}, {"weibullSize", &E::weibullSize},
        {"sideWallFriction", &E::sideWallFriction}, {"rollingCoefficient", &E::rollingCoefficient},
        {"rollingStiffness", &E::rollingStiffness}});
    effects.def_readwrite("weibullSeed", &E::weibullSeed).def("validate", &E::validate);
    py::def("weibullStrengthFactor", +[](const EffectParams& p, long grain, double d) {
        return weibullStrengthFactor(p, std::uint64_t(grain), d);
    });

    py::class_<SuctionStiffnessMap>("SuctionStiffnessMap", py::no_init)
        .def("table", mapTable).staticmethod("table")
        .def("parametric", &SuctionStiffnessMap::parametric).staticmethod("parametric")
        .def("study", &SuctionStiffnessMap::study).staticmethod("study")
        .def("__call__", &SuctionStiffnessMap::operator())
        .add_property("kind", +[](SuctionStiffnessMap& m) { return m.kind == SuctionStiffnessMap::Kind::Table ? "table" : "parametric"; })
        .add_property("suctions", +[](SuctionStiffnessMap& m) { return mapPoints(m, true); })
        .add_property("stiffnesses", +[](SuctionStiffnessMap& m) { return mapPoints(m, false); });
    py::def("kelvinSuction", kelvinSuction, (py::arg("relativeHumidity"), py::arg("temperature") = 293.15));
    py::def("relativeHumidityFromSuction", relativeHumidityFromSuction, (py::arg("suction"), py::arg("temperature") = 293.15));
}

}  // namespace rockfill::bindings
