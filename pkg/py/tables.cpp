// The scene's tables (rows of float64, which the Python package turns into dicts of numpy arrays)
// and their column names, exported as _rockfill.*_COLUMNS: the names are defined once, next to
// each record type (tableColumns), and a row must give one value per name.
#include <array>
#include <string>
#include <tuple>
#include "../dem/BondedClumpModel.hpp"
#include "bindings.hpp"

namespace rockfill::bindings {

namespace {
template <std::size_t N>
py::tuple columnTuple(const std::array<const char*, N>& names) {
    py::list l;
    for (const char* n : names) l.append(std::string(n));
    return py::tuple(l);
}

// One row of the table of `Record`, its values in the order of Record::tableColumns.
template <class Record, class... V>
std::array<double, Record::tableColumns.size()> row(V... v) {
    static_assert(sizeof...(V) == Record::tableColumns.size(), "one value per column of Record::tableColumns");
    return {double(v)...};
}

// The rows of the items that keep(item) selects, as one float64 buffer.
template <class Items, class Keep, class Row>
py::object tableOf(const Items& items, Keep keep, Row makeRow) {
    std::vector<double> v;
    v.reserve(items.size() * std::tuple_size_v<decltype(makeRow(*items.begin()))>);
    for (const auto& k : items) {
        if (!keep(k)) continue;
        const auto r = makeRow(k);
        v.insert(v.end(), r.begin(), r.end());
    }
    return bytesOf(v);
}
const auto everyRow = [](const auto&) { return true; };

// Only touching pairs unless all=True.
py::object contactTable(Scene& s, bool all) {
    return tableOf(s.contacts, [&](const DiskContact& k) { return all || k.touching; }, [](const DiskContact& k) {
        return row<DiskContact>(k.a, k.b, k.point.x, k.point.y, k.normal.x, k.normal.y, k.fn, k.fs, k.force.x, k.force.y,
                                k.phys.kn, k.phys.ks);
    });
}

py::object wallContactTable(Scene& s, bool all) {
    return tableOf(s.wallContacts, [&](const WallContact& k) { return all || k.touching; }, [&](const WallContact& k) {
        const Vec2 n = s.walls[k.wall].normal;
        return row<WallContact>(k.wall, k.disk, k.point.x, k.point.y, n.x, n.y, k.fn, k.fs, k.force.x, k.force.y, k.phys.kn);
    });
}

py::object bondTable(Scene& s) {
    return tableOf(BondedClumpModel::of(s).bonds.list, everyRow, [](const ParallelBond& k) {
        return row<ParallelBond>(k.a, k.b, k.grain, k.intact, k.point.x, k.point.y, k.normal.x, k.normal.y, k.fn, k.fs,
                                 k.moment, k.sigma, k.tau, k.kn, k.ks, k.tensile, k.shear, k.strengthFactor, k.damage,
                                 k.radius);
    });
}

py::object breakTable(Scene& s) {
    return tableOf(BondedClumpModel::of(s).bonds.breakEvents, everyRow, [](const BondBreakEvent& e) {
        return row<BondBreakEvent>(e.iter, e.time, e.labTime, e.stage, e.bond, e.a, e.b, e.grain, e.mode, e.x, e.y, e.sigma,
                                   e.tau, e.damage);
    });
}

// A list of dicts, one per change, keyed by SuctionChange::tableColumns.
py::list suctionLog(Scene& s) {
    constexpr auto& keys = SuctionChange::tableColumns;
    py::list l;
    for (const auto& c : BondedClumpModel::of(s).suctionLog) {
        const std::array<py::object, keys.size()> values{py::object(c.iter),   py::object(c.time),  py::object(c.labTime),
                                                         py::object(c.stage),  py::object(c.before), py::object(c.after),
                                                         py::object(c.bondKn)};
        py::dict d;
        for (std::size_t i = 0; i < keys.size(); ++i) d[keys[i]] = values[i];
        l.append(d);
    }
    return l;
}
}  // namespace

void exportTables(SceneClass& scene) {
    py::scope().attr("CONTACT_COLUMNS") = columnTuple(DiskContact::tableColumns);
    py::scope().attr("WALL_CONTACT_COLUMNS") = columnTuple(WallContact::tableColumns);
    py::scope().attr("BOND_COLUMNS") = columnTuple(ParallelBond::tableColumns);
    py::scope().attr("BREAK_EVENT_COLUMNS") = columnTuple(BondBreakEvent::tableColumns);
    py::scope().attr("SUCTION_CHANGE_COLUMNS") = columnTuple(SuctionChange::tableColumns);
    scene.def("_contactTable", contactTable)
        .def("_wallContactTable", wallContactTable)
        .def("_bondTable", bondTable)
        .def("_breakTable", breakTable)
        .def("suctionLog", suctionLog);
}

}  // namespace rockfill::bindings
