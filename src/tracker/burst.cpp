// Bursting a bubble: its films against open air vanish, its walls against other bubbles now
// separate those bubbles from the air it burst into, and its label is retired.
#include <algorithm>
#include <map>
#include <string>

#include "plateau/error.hpp"
#include "plateau/geometry.hpp"
#include "plateau/mesh.hpp"
#include "plateau/tracker.hpp"

namespace plateau {

void burst_region(FoamMesh& mesh, Label region) {
  RegionTable& regions = mesh.regions();
  if (!regions.contains(region) || !regions.is_closed(region)) {
    throw InputError("burst_region: region " + std::to_string(region) + " is not a live closed region");
  }
  // The air it bursts into: the open region it shares most film area with.
  std::map<Label, double> contact;
  for (FaceId f : mesh.faces()) {
    const FaceLabels l = mesh.labels(f);
    if (!l.touches(region)) continue;
    const Label other = l.other(region);
    if (regions.is_open(other)) contact[other] += face_area(mesh, f);
  }
  if (contact.empty()) {
    throw InputError("burst_region: region " + std::to_string(region) + " touches no open region, so it cannot burst");
  }
  const Label air = std::max_element(contact.begin(), contact.end(), [](const auto& a, const auto& b) {
                      return a.second < b.second || (a.second == b.second && a.first > b.first);
                    })->first;
  std::vector<Index> touched;
  for (FaceId f : mesh.faces()) {
    const FaceLabels l = mesh.labels(f);
    if (!l.touches(region)) continue;
    const Label other = l.other(region);
    if (regions.is_open(other)) {
      for (Index v : mesh.tri(f)) touched.push_back(v);
      mesh.remove_face(f);
    } else {
      mesh.set_labels(f, l.front == region ? FaceLabels{air, l.back} : FaceLabels{l.front, air});
    }
  }
  std::sort(touched.begin(), touched.end());
  touched.erase(std::unique(touched.begin(), touched.end()), touched.end());
  for (Index v : touched) {
    if (mesh.alive(VertexId(v)) && mesh.vertex_faces(VertexId(v)).empty()) mesh.remove_vertex(VertexId(v));
  }
  regions.set_dead(region);
  mesh.compact();
}

}  // namespace plateau
