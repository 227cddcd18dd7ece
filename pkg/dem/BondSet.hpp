// The parallel bonds of a scene (docs/parallel-bond.md): the list in creation order (a bond's
// index is its id in tables and events), the body index that the force sums walk, and the break
// log. Owned by BondedClumpModel, which makes the bonds; the per-step law is InteractionLoop's.
#pragma once
#include <cstddef>
#include <cstdint>
#include <vector>
#include "Effects.hpp"
#include "ParallelBond.hpp"

namespace rockfill {

class Scene;
struct BodyStiffness;

class BondSet {
public:
    std::vector<ParallelBond> list;
    // Body -> bonds (CSR, as the contacts' index): entry 2 i + side, side 0 for disk a, 1 for b.
    std::vector<int> bodyStart, bodyEntry;
    std::vector<BondBreakEvent> breakEvents;

    bool empty() const { return list.empty(); }
    std::size_t size() const { return list.size(); }
    long intact() const;
    // (a, b) as one sortable key, a < b; keys() of all bonds, sorted (to refuse a second bond).
    static std::uint64_t key(int a, int b) { return (std::uint64_t(a) << 32) | std::uint32_t(b); }
    std::vector<std::uint64_t> keys() const;

    // Remakes the body index from the list: a function of the list alone.
    void buildIndex(const Scene& s);
    // E3 Weibull factor of every bond, from its grain (1 with E3 off).
    void setStrengthFactors(const Scene& s, const EffectParams& e);
    // Fragment label of every body: connected components of bodies through intact bonds.
    std::vector<int> fragmentLabels(const Scene& s) const;

    // Logs this step's breaks (brokeNow), in bond order, at the scene's lab time.
    void recordBreaks(Scene& s);
    // Logs bond i's break at lab time t, then clears its forces (the event keeps the stresses).
    void recordBreak(Scene& s, std::size_t i, double atLabTime);

    // The intact bonds' share of the critical step (springs kn A, ks A at the bond point and the
    // bending spring kn I), of the unbalanced force and of the elastic energy.
    void addStiffness(const Scene& s, BodyStiffness& k) const;
    void addForceMagnitudes(double& sum, long& count) const;
    double elasticEnergy() const;
};

}  // namespace rockfill
