#include "plateau/mesh.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_reduce.h>

#include <algorithm>
#include <numeric>
#include <sstream>

#include "plateau/error.hpp"
#include "plateau/mesh_data.hpp"

namespace plateau {

VertexId FoamMesh::add_vertex(const Vec3& position, const Vec3& velocity, bool constrained) {
  pos_.push_back(position);
  vel_.push_back(velocity);
  constrained_.push_back(constrained ? 1 : 0);
  vertex_alive_.push_back(1);
  vfaces_.push_back({fpool_.size(), 0, 0});
  for (auto& [name, values] : attrs_) values.push_back(0.0);
  return VertexId(static_cast<Index>(pos_.size()) - 1);
}

FaceId FoamMesh::add_face(const Tri& vertices, FaceLabels labels) {
  for (Index v : vertices) {
    if (!alive(VertexId(v))) {
      std::ostringstream os;
      os << "add_face: vertex " << v << " does not exist";
      throw TopologyError(os.str());
    }
  }
  if (vertices[0] == vertices[1] || vertices[1] == vertices[2] || vertices[0] == vertices[2]) {
    std::ostringstream os;
    os << "add_face: repeated vertex in (" << vertices[0] << ", " << vertices[1] << ", "
       << vertices[2] << ")";
    throw TopologyError(os.str());
  }
  const Index f = static_cast<Index>(tris_.size());
  tris_.push_back(vertices);
  labels_.push_back(labels);
  face_alive_.push_back(1);
  for (Index v : vertices) link_face(v, f);
  if (labels.front >= 0) regions_.ensure(labels.front);
  if (labels.back >= 0) regions_.ensure(labels.back);
  return FaceId(f);
}

void FoamMesh::link_face(Index v, Index f) {
  FaceList& l = vfaces_[static_cast<std::size_t>(v)];
  if (l.count == l.capacity) {
    const Index capacity = std::max<Index>(8, 2 * l.capacity);
    if (l.start + static_cast<std::size_t>(l.capacity) == fpool_.size()) {
      fpool_.resize(l.start + static_cast<std::size_t>(capacity));  // the last list grows in place
    } else {
      const std::size_t start = fpool_.size();
      fpool_.resize(start + static_cast<std::size_t>(capacity));
      std::copy_n(fpool_.begin() + static_cast<std::ptrdiff_t>(l.start), l.count,
                  fpool_.begin() + static_cast<std::ptrdiff_t>(start));
      l.start = start;
    }
    l.capacity = capacity;
    adjacency_packed_ = false;
  }
  fpool_[l.start + static_cast<std::size_t>(l.count)] = f;
  ++l.count;
}

void FoamMesh::unlink_face(Index f) {
  for (Index v : tris_[static_cast<std::size_t>(f)]) {
    FaceList& l = vfaces_[static_cast<std::size_t>(v)];
    const auto first = fpool_.begin() + static_cast<std::ptrdiff_t>(l.start);
    const auto last = first + l.count;
    auto it = std::find(first, last, f);
    PLATEAU_ASSERT(it != last, "adjacency lost a face");
    *it = *(last - 1);
    --l.count;
  }
}

void FoamMesh::pack_adjacency() {
  // Room for two more faces per vertex: a flip or a split around it then rarely moves its list.
  constexpr Index kRoom = 2;
  const std::size_t nv = pos_.size();
  vfaces_.resize(nv);
  for (FaceList& l : vfaces_) l.count = 0;
  const auto valid = [nv](Index v) { return v >= 0 && static_cast<std::size_t>(v) < nv; };
  for (const Tri& t : tris_) {
    for (Index v : t) {
      if (valid(v)) ++vfaces_[static_cast<std::size_t>(v)].count;
    }
  }
  std::size_t start = 0;
  for (FaceList& l : vfaces_) {
    l.start = start;
    l.capacity = l.count + kRoom;
    start += static_cast<std::size_t>(l.capacity);
    l.count = 0;
  }
  fpool_.resize(start);
  for (std::size_t f = 0; f < tris_.size(); ++f) {
    for (Index v : tris_[f]) {
      if (!valid(v)) continue;
      FaceList& l = vfaces_[static_cast<std::size_t>(v)];
      fpool_[l.start + static_cast<std::size_t>(l.count)] = static_cast<Index>(f);
      ++l.count;
    }
  }
  adjacency_packed_ = true;
}

void FoamMesh::remove_face(FaceId f) {
  PLATEAU_ASSERT(alive(f), "remove_face on a dead face");
  unlink_face(f.idx);
  face_alive_[static_cast<std::size_t>(f.idx)] = 0;
  ++dead_faces_;
}

void FoamMesh::remove_vertex(VertexId v) {
  PLATEAU_ASSERT(alive(v), "remove_vertex on a dead vertex");
  if (vfaces_[static_cast<std::size_t>(v.idx)].count != 0) {
    throw TopologyError("remove_vertex: vertex " + std::to_string(v.idx) + " still has faces");
  }
  vertex_alive_[static_cast<std::size_t>(v.idx)] = 0;
  ++dead_vertices_;
}

void FoamMesh::flip_orientation(FaceId f) {
  auto& t = tris_[static_cast<std::size_t>(f.idx)];
  std::swap(t[1], t[2]);
  labels_[static_cast<std::size_t>(f.idx)] = labels_[static_cast<std::size_t>(f.idx)].flipped();
}

void FoamMesh::copy_without_adjacency(const FoamMesh& from) {
  if (from.has_tombstones() || from.vfaces_.size() != from.pos_.size()) {
    *this = from;
    return;
  }
  pos_ = from.pos_;
  vel_ = from.vel_;
  constrained_ = from.constrained_;
  vertex_alive_ = from.vertex_alive_;
  attrs_ = from.attrs_;
  tris_ = from.tris_;
  labels_ = from.labels_;
  face_alive_ = from.face_alive_;
  dead_vertices_ = 0;
  dead_faces_ = 0;
  regions_ = from.regions_;
  std::vector<FaceList>().swap(vfaces_);
  std::vector<Index>().swap(fpool_);
  adjacency_packed_ = false;
}

void FoamMesh::restore_adjacency() {
  if (vfaces_.size() != pos_.size()) pack_adjacency();
}

CompactionMap FoamMesh::compact() {
  CompactionMap map;
  if (!has_tombstones()) {
    // Nothing to sweep, and every face list is already in ascending face order (faces are
    // appended in index order; only a removal reorders a list): only lists that moved or grew
    // since the last packing are laid out again (the same lists, in vertex order).
    if (!adjacency_packed_) pack_adjacency();
    map.vertex.resize(pos_.size());
    map.face.resize(tris_.size());
    std::iota(map.vertex.begin(), map.vertex.end(), Index(0));
    std::iota(map.face.begin(), map.face.end(), Index(0));
    return map;
  }
  map.vertex.assign(pos_.size(), kInvalidIndex);
  map.face.assign(tris_.size(), kInvalidIndex);
  Index nv = 0;
  for (std::size_t i = 0; i < pos_.size(); ++i) {
    if (!vertex_alive_[i]) continue;
    map.vertex[i] = nv;
    const auto j = static_cast<std::size_t>(nv);
    pos_[j] = pos_[i];
    vel_[j] = vel_[i];
    constrained_[j] = constrained_[i];
    for (auto& [name, values] : attrs_) values[j] = values[i];
    ++nv;
  }
  Index nf = 0;
  for (std::size_t i = 0; i < tris_.size(); ++i) {
    if (!face_alive_[i]) continue;
    map.face[i] = nf;
    const auto j = static_cast<std::size_t>(nf);
    Tri t = tris_[i];
    for (Index& v : t) v = map.vertex[static_cast<std::size_t>(v)];
    tris_[j] = t;
    labels_[j] = labels_[i];
    ++nf;
  }
  const auto nvs = static_cast<std::size_t>(nv);
  const auto nfs = static_cast<std::size_t>(nf);
  pos_.resize(nvs);
  vel_.resize(nvs);
  constrained_.resize(nvs);
  for (auto& [name, values] : attrs_) values.resize(nvs);
  vertex_alive_.assign(nvs, 1);
  tris_.resize(nfs);
  labels_.resize(nfs);
  face_alive_.assign(nfs, 1);
  pack_adjacency();
  dead_vertices_ = 0;
  dead_faces_ = 0;
  return map;
}

std::vector<VertexId> FoamMesh::vertices() const {
  std::vector<VertexId> out;
  out.reserve(static_cast<std::size_t>(num_vertices()));
  for (Index i = 0; i < vertex_slots(); ++i) {
    if (vertex_alive_[static_cast<std::size_t>(i)]) out.emplace_back(i);
  }
  return out;
}

std::vector<FaceId> FoamMesh::faces() const {
  std::vector<FaceId> out;
  out.reserve(static_cast<std::size_t>(num_faces()));
  for (Index i = 0; i < face_slots(); ++i) {
    if (face_alive_[static_cast<std::size_t>(i)]) out.emplace_back(i);
  }
  return out;
}

std::vector<double>& FoamMesh::vertex_attribute(const std::string& name) {
  auto it = attrs_.find(name);
  if (it == attrs_.end()) it = attrs_.emplace(name, std::vector<double>(pos_.size(), 0.0)).first;
  return it->second;
}

std::vector<FaceId> FoamMesh::edge_faces(VertexId a, VertexId b) const {
  std::vector<FaceId> out;
  out.reserve(2);
  for (Index f : vertex_faces(a)) {
    const Tri& t = tris_[static_cast<std::size_t>(f)];
    if (t[0] == b.idx || t[1] == b.idx || t[2] == b.idx) out.emplace_back(f);
  }
  std::sort(out.begin(), out.end());
  return out;
}

Index FoamMesh::edge_face_count(VertexId a, VertexId b) const {
  Index n = 0;
  for (Index f : vertex_faces(a)) {
    const Tri& t = tris_[static_cast<std::size_t>(f)];
    n += (t[0] == b.idx || t[1] == b.idx || t[2] == b.idx) ? 1 : 0;
  }
  return n;
}

std::vector<VertexId> FoamMesh::vertex_neighbors(VertexId v) const {
  // One allocation: every other corner of every face, sorted, duplicates dropped.
  const auto faces = vertex_faces(v);
  std::vector<VertexId> out;
  out.reserve(2 * faces.size());
  for (Index f : faces) {
    for (Index w : tris_[static_cast<std::size_t>(f)]) {
      if (w != v.idx) out.emplace_back(w);
    }
  }
  std::sort(out.begin(), out.end());
  out.erase(std::unique(out.begin(), out.end()), out.end());
  return out;
}

Label FoamMesh::label_bound() const {
  const Label m = tbb::parallel_reduce(
      tbb::blocked_range<std::size_t>(0, tris_.size(), 16384), Label(-1),
      [&](const tbb::blocked_range<std::size_t>& r, Label top) {
        for (std::size_t f = r.begin(); f < r.end(); ++f) {
          if (face_alive_[f]) top = std::max({top, labels_[f].front, labels_[f].back});
        }
        return top;
      },
      [](Label a, Label b) { return std::max(a, b); });
  return m + 1;
}

FoamMesh FoamMesh::from_data(const MeshData& data) {
  FoamMesh mesh;
  const std::size_t nv = data.positions.size();
  for (std::size_t i = 0; i < nv; ++i) {
    const Vec3 vel = i < data.velocities.size() ? data.velocities[i] : Vec3::Zero();
    const bool c = i < data.constrained.size() && data.constrained[i] != 0;
    mesh.add_vertex(data.positions[i], vel, c);
  }
  for (const auto& [name, values] : data.vertex_scalars) {
    auto& attr = mesh.vertex_attribute(name);
    for (std::size_t i = 0; i < nv && i < values.size(); ++i) attr[i] = values[i];
  }
  mesh.tris_.reserve(data.triangles.size());
  for (std::size_t f = 0; f < data.triangles.size(); ++f) {
    const FaceLabels l = f < data.labels.size() ? data.labels[f] : FaceLabels{};
    // Raw insertion: validate() reports bad indices and labels with the face's number.
    mesh.tris_.push_back(data.triangles[f]);
    mesh.labels_.push_back(l);
    mesh.face_alive_.push_back(1);
    for (Index v : data.triangles[f]) {
      if (v >= 0 && static_cast<std::size_t>(v) < nv) mesh.link_face(v, static_cast<Index>(f));
    }
    if (l.front >= 0) mesh.regions_.ensure(l.front);
    if (l.back >= 0) mesh.regions_.ensure(l.back);
  }
  return mesh;
}

MeshData FoamMesh::to_data() const {
  MeshData d;
  std::vector<Index> remap(pos_.size(), kInvalidIndex);
  bool any_constrained = false;
  bool any_velocity = false;
  for (std::size_t i = 0; i < pos_.size(); ++i) {
    if (!vertex_alive_[i]) continue;
    remap[i] = static_cast<Index>(d.positions.size());
    d.positions.push_back(pos_[i]);
    d.velocities.push_back(vel_[i]);
    d.constrained.push_back(constrained_[i]);
    any_constrained = any_constrained || constrained_[i] != 0;
    any_velocity = any_velocity || vel_[i].squaredNorm() > 0;
  }
  if (!any_velocity) d.velocities.clear();
  if (!any_constrained) d.constrained.clear();
  for (const auto& [name, values] : attrs_) {
    auto& out = d.vertex_scalars[name];
    for (std::size_t i = 0; i < pos_.size(); ++i) {
      if (vertex_alive_[i]) out.push_back(values[i]);
    }
  }
  for (std::size_t f = 0; f < tris_.size(); ++f) {
    if (!face_alive_[f]) continue;
    Tri t = tris_[f];
    for (Index& v : t) v = remap[static_cast<std::size_t>(v)];
    d.triangles.push_back(t);
    d.labels.push_back(labels_[f]);
  }
  return d;
}

}  // namespace plateau
