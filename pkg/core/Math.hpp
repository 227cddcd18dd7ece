// Small 2D vector helpers used by the kernels. Eigen would serve, but the hot loops work on
// plain SoA arrays of doubles, so two scalars per vector are all we need here.
#pragma once
#include <cmath>

namespace rockfill {

struct Vec2 {
    double x = 0.0, y = 0.0;
    Vec2() = default;
    Vec2(double x_, double y_) : x(x_), y(y_) {}
    Vec2 operator+(Vec2 o) const { return {x + o.x, y + o.y}; }
    Vec2 operator-(Vec2 o) const { return {x - o.x, y - o.y}; }
    Vec2 operator*(double s) const { return {x * s, y * s}; }
    Vec2& operator+=(Vec2 o) { x += o.x; y += o.y; return *this; }
    Vec2& operator-=(Vec2 o) { x -= o.x; y -= o.y; return *this; }
};

inline double dot(Vec2 a, Vec2 b) { return a.x * b.x + a.y * b.y; }
// z-component of the 3D cross product a x b.
inline double cross(Vec2 a, Vec2 b) { return a.x * b.y - a.y * b.x; }
// omega (about z) x r.
inline Vec2 crossW(double w, Vec2 r) { return {-w * r.y, w * r.x}; }
inline double norm(Vec2 a) { return std::sqrt(dot(a, a)); }
inline Vec2 rotate(Vec2 a, double c, double s) { return {c * a.x - s * a.y, s * a.x + c * a.y}; }
inline double sgn(double v) { return (v > 0.0) - (v < 0.0); }

}  // namespace rockfill
