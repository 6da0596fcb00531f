// Built-in scene geometry: each generator returns a labelled mesh at a given resolution, with its
// open regions, constrained (wire) vertices and, where one is known, the analytic area of the
// steady state.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "plateau/mesh.hpp"

namespace plateau {

struct GeneratedScene {
  FoamMesh mesh;
  std::vector<Label> open_regions;
  /// Area of the steady state when it is known in closed form (sphere, double bubble, catenoid).
  std::optional<double> analytic_area;
};

/// Cells of a box grid, each labelled with a region (0 = outside); films are made on every unit
/// face between cells of different labels, each face an n×n grid of vertices shared along cell
/// edges (so junction curves are conforming). `cells` is indexed [x][y][z] flattened as
/// x + nx*(y + ny*z); `cell_size` scales the unit cells; the grid is centred on the origin.
FoamMesh make_cell_complex(int nx, int ny, int nz, const std::vector<Label>& cells, double cell_size,
                           int resolution);

/// A single cubic bubble of volume `volume` (region 1 in air 0); resolution = grid per face side.
GeneratedScene make_cube_bubble(int resolution, double volume = 8.0);
/// Two equal cubic cells side by side (regions 1, 2 in air 0), each of volume `volume`.
GeneratedScene make_double_bubble(int resolution, double volume = 2.0612);
/// Open cylinder between two constrained rings of radius a·cosh(b/a) at z = ±b (regions 0
/// outside, 1 inside, both open); `segments` around each ring.
GeneratedScene make_catenoid(int segments, double a = 0.39565, double b = 0.28);
/// Films on the 12 edges of the wire cube [-1,1]³ around a central cubic bubble of half-size
/// `inner` (region 6); the six open regions 0..5 are the air reached through faces +x,-x,+y,-y,
/// +z,-z. `resolution` = grid per bubble face side.
GeneratedScene make_cube_frame(int resolution, double inner = 0.4);

/// A film spanning a closed twisted wire (R cos t, R sin t, amplitude·sin(twist·t)), as a disc of
/// `rings` concentric rings with about equal spacing, starting as the cone from the centre to the
/// wire; the wire ring is constrained. Regions 0 (above) and 1 (below), both open.
GeneratedScene make_twisted_wire(int rings, double radius = 1.0, double amplitude = 0.3, int twist = 2);

// ---- topology-change scenes (generators_foam.cpp) ---------------------------------------

/// `cells`³ cubic cells of volume `cell_volume` in air 0, each its own bubble: labels 1..cells³
/// with x fastest (label 1 + x + cells·(y + cells·z)); `resolution` = grid per cell face side
/// (5 cells at resolution 4: 5886 vertices, 14400 faces). Throws InputError for cells outside
/// [1, 40] or a non-positive volume.
GeneratedScene make_lattice(int cells, int resolution, double cell_volume = 1.0);
/// Six cubic bubbles of volume `volume` (labels 1–3 in the front row, 4–6 in the back row, in
/// air 0), the back row shifted by half a bubble along x so that bubbles meet only on triple
/// borders and tetrahedral quad points. `resolution` = grid per bubble face side, even (12:
/// 4117 vertices, 8496 faces). Throws InputError for an odd resolution.
GeneratedScene make_six_bubbles(int resolution, double volume = 1.0);
/// The labels of a `cells`³ block for make_foam (indexed x + cells·(y + cells·z), labels 1..N
/// in order of first cell): groups of 1 to 4 face-connected cells drawn with std::mt19937_64
/// seeded by `seed`, the same on every platform.
std::vector<Label> foam_cell_labels(int cells, std::uint64_t seed);
/// A foam of bubbles of 1 to 4 cubic cells of volume `cell_volume` each (labels of
/// foam_cell_labels(), in air 0): films only between different bubbles. `resolution` = grid per
/// cell face side (5 cells at resolution 4, seed 1: 54 bubbles, 5223 vertices). Where four
/// bubbles meet on a cell edge the start needs T1 moves.
GeneratedScene make_foam(int cells, int resolution, std::uint64_t seed, double cell_volume = 1.0);
/// Two cubic bubbles of volume `volume` (region 1 at −x, 2 at +x, in air 0) with facing sides
/// `gap` apart, every vertex moving at `speed` towards the other bubble. `resolution` = grid per
/// face side (10: 1204 vertices). The analytic area is the double bubble's they merge into.
GeneratedScene make_two_bubbles(int resolution, double volume = 1.0, double gap = 0.6,
                                double speed = 0.5);
/// A flat film at z = 0 spanning the wire square [−half_width, half_width]² (its border
/// vertices constrained; region 0 above, 1 below, both open) and a cubic bubble (region 2,
/// volume `volume`) centred above it with its bottom face at z = `gap`, every bubble vertex
/// moving down at `speed`. `resolution` = grid per bubble face side; the film has the same
/// spacing (10: 1563 vertices).
GeneratedScene make_bubble_on_film(int resolution, double volume = 1.0, double gap = 0.3,
                                   double speed = 0.5, double half_width = 1.5);

/// Catenoid area π a² (sinh(2b/a) + 2b/a).
double catenoid_area(double a, double b);
/// The neck parameter a of the stable catenoid spanning rings of radius r at z = ±b (the larger
/// root of r = a cosh(b/a)); nullopt when no catenoid exists (r/b below 1.5089).
std::optional<double> catenoid_neck(double ring_radius, double b);
/// Area of the standard double bubble of two equal volumes V: (27π/4)(8V/(9π))^{2/3}.
double equal_double_bubble_area(double volume);
/// Area of the standard double bubble enclosing volumes v1 and v2: three spherical caps meeting at
/// 120° along a circle, the wall's curvature the difference of the outer ones'. Solved numerically
/// (bisection on the radius ratio; relative accuracy about 1e-14). InputError unless both > 0.
double standard_double_bubble_area(double v1, double v2);
/// Area of the sphere of volume V: (36π V²)^{1/3}.
double sphere_area(double volume);

}  // namespace plateau
