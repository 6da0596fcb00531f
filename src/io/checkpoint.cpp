// Checkpoint file: magic, version, payload length, payload, FNV-1a checksum of the payload.
// Every number is stored as its exact little-endian bytes.
#include "plateau/checkpoint.hpp"

#include <bit>
#include <cstring>
#include <fstream>
#include <sstream>
#include <string_view>

#include "plateau/atomic_file.hpp"
#include "plateau/error.hpp"

namespace plateau {

namespace {

static_assert(std::endian::native == std::endian::little,
              "checkpoints assume a little-endian host");

constexpr char kMagic[8] = {'P', 'L', 'A', 'T', 'C', 'K', 'P', 'T'};
constexpr std::uint32_t kVersion = 5;

std::uint64_t fnv1a(std::string_view bytes) {
  std::uint64_t h = 1469598103934665603ull;
  for (unsigned char c : bytes) {
    h ^= c;
    h *= 1099511628211ull;
  }
  return h;
}

class Writer {
 public:
  template <class T>
  void put(const T& v) {
    static_assert(std::is_trivially_copyable_v<T>);
    const auto* p = reinterpret_cast<const char*>(&v);
    bytes_.append(p, sizeof(T));
  }
  void put_vec(const Vec3& v) {
    put(v.x());
    put(v.y());
    put(v.z());
  }
  void put_string(const std::string& s) {
    put<std::uint64_t>(s.size());
    bytes_ += s;
  }
  [[nodiscard]] const std::string& bytes() const { return bytes_; }

 private:
  std::string bytes_;
};

class Reader {
 public:
  Reader(std::string_view bytes, std::string file) : bytes_(bytes), file_(std::move(file)) {}
  template <class T>
  T get() {
    T v;
    need(sizeof(T));
    std::memcpy(&v, bytes_.data() + pos_, sizeof(T));
    pos_ += sizeof(T);
    return v;
  }
  Vec3 get_vec() {
    const double x = get<double>();
    const double y = get<double>();
    const double z = get<double>();
    return {x, y, z};
  }
  std::string get_string() {
    const auto n = get<std::uint64_t>();
    need(n);
    std::string s(bytes_.substr(pos_, n));
    pos_ += n;
    return s;
  }
  /// A count of items of at least `item_bytes` each, checked against the bytes left.
  std::uint64_t get_count(std::size_t item_bytes) {
    const auto n = get<std::uint64_t>();
    if (item_bytes > 0 && n > (bytes_.size() - pos_) / item_bytes)
      corrupt("a count exceeds the file size");
    return n;
  }
  [[noreturn]] void corrupt(const std::string& what) const {
    throw InputError(file_ + ": corrupt checkpoint: " + what);
  }
  [[nodiscard]] bool at_end() const { return pos_ == bytes_.size(); }

 private:
  void need(std::uint64_t n) const {
    if (n > bytes_.size() - pos_) corrupt("truncated data");
  }
  std::string_view bytes_;
  std::size_t pos_ = 0;
  std::string file_;
};

void put_tracker_settings(Writer& w, const TrackerSettings& s) {
  w.put<std::uint8_t>(s.enabled);
  w.put(s.edge_length);
  w.put(s.min_edge_ratio);
  w.put(s.max_edge_ratio);
  w.put(s.min_angle_deg);
  w.put(s.max_angle_deg);
  w.put(s.split_angle_deg);
  w.put(s.min_area_ratio);
  w.put<std::uint8_t>(s.flips);
  w.put<std::uint8_t>(s.smoothing);
  w.put(s.smoothing_weight);
  w.put(s.smoothing_angle_deg);
  w.put(s.junction_edge_ratio);
  w.put(s.grading);
  w.put(s.junction_refine_from_step);
  w.put<std::uint8_t>(s.check_clearance);
  w.put<std::uint8_t>(s.topology_changes);
  w.put<std::uint8_t>(s.t1);
  w.put(s.merge_distance);
  w.put(s.patch_distance);
  w.put(s.pinch_length);
  w.put(s.t1_distance);
  w.put(s.t1_collapse);
}

TrackerSettings get_tracker_settings(Reader& r) {
  TrackerSettings s;
  s.enabled = r.get<std::uint8_t>() != 0;
  s.edge_length = r.get<double>();
  s.min_edge_ratio = r.get<double>();
  s.max_edge_ratio = r.get<double>();
  s.min_angle_deg = r.get<double>();
  s.max_angle_deg = r.get<double>();
  s.split_angle_deg = r.get<double>();
  s.min_area_ratio = r.get<double>();
  s.flips = r.get<std::uint8_t>() != 0;
  s.smoothing = r.get<std::uint8_t>() != 0;
  s.smoothing_weight = r.get<double>();
  s.smoothing_angle_deg = r.get<double>();
  s.junction_edge_ratio = r.get<double>();
  s.grading = r.get<double>();
  s.junction_refine_from_step = r.get<std::int64_t>();
  s.check_clearance = r.get<std::uint8_t>() != 0;
  s.topology_changes = r.get<std::uint8_t>() != 0;
  s.t1 = r.get<std::uint8_t>() != 0;
  s.merge_distance = r.get<double>();
  s.patch_distance = r.get<double>();
  s.pinch_length = r.get<double>();
  s.t1_distance = r.get<double>();
  s.t1_collapse = r.get<double>();
  return s;
}

void put_report(Writer& w, const TrackerReport& t) {
  for (std::int64_t v : {t.splits, t.collapses, t.flips, t.smoothed, t.refused, t.merges, t.pinches,
                         t.bursts, t.t1}) {
    w.put(v);
  }
  w.put(t.ms);
}

TrackerReport get_report(Reader& r) {
  TrackerReport t;
  for (std::int64_t* v : {&t.splits, &t.collapses, &t.flips, &t.smoothed, &t.refused, &t.merges,
                          &t.pinches, &t.bursts, &t.t1}) {
    *v = r.get<std::int64_t>();
  }
  t.ms = r.get<double>();
  return t;
}

}  // namespace

void write_checkpoint(const std::filesystem::path& file, const RunState& s) {
  const FoamMesh& mesh = s.mesh;
  PLATEAU_ASSERT(!mesh.has_tombstones(), "checkpoint of a mesh with tombstones");
  Writer w;
  w.put(s.step);
  w.put(s.time);
  w.put(s.substeps_total);
  w.put(s.next_frame);
  w.put_string(s.scene_json);
  w.put<std::uint64_t>(s.tracked_regions.size());
  for (Label l : s.tracked_regions) w.put(l);
  put_tracker_settings(w, s.tracker);
  put_report(w, s.tracker_totals);
  w.put<std::uint64_t>(s.ramps.size());
  for (const VolumeRamp& r : s.ramps) {
    w.put(r.region);
    w.put(r.from);
    w.put(r.to);
    w.put(r.start_step);
    w.put(r.over_steps);
  }
  const Index nv = mesh.vertex_slots();
  w.put<std::uint64_t>(static_cast<std::uint64_t>(nv));
  for (Index v = 0; v < nv; ++v) {
    w.put_vec(mesh.position(VertexId(v)));
    w.put_vec(mesh.velocity(VertexId(v)));
    w.put<std::uint8_t>(mesh.constrained(VertexId(v)) ? 1 : 0);
  }
  w.put<std::uint64_t>(mesh.vertex_attributes().size());
  for (const auto& [name, values] : mesh.vertex_attributes()) {
    w.put_string(name);
    for (Index v = 0; v < nv; ++v) w.put(values[static_cast<std::size_t>(v)]);
  }
  const Index nf = mesh.face_slots();
  w.put<std::uint64_t>(static_cast<std::uint64_t>(nf));
  for (Index f = 0; f < nf; ++f) {
    const Tri& t = mesh.tri(FaceId(f));
    const FaceLabels l = mesh.labels(FaceId(f));
    for (Index i : t) w.put(i);
    w.put(l.front);
    w.put(l.back);
  }
  const RegionTable& regions = mesh.regions();
  w.put<std::uint64_t>(static_cast<std::uint64_t>(regions.size()));
  for (Label l = 0; l < regions.size(); ++l) {
    w.put(static_cast<std::uint8_t>(regions[l].kind));
    w.put(regions[l].target_volume);
  }

  const std::string& payload = w.bytes();
  AtomicFile out(file);
  std::ostream& os = out.stream();
  os.write(kMagic, sizeof(kMagic));
  const std::uint32_t version = kVersion;
  os.write(reinterpret_cast<const char*>(&version), sizeof(version));
  const std::uint64_t size = payload.size();
  os.write(reinterpret_cast<const char*>(&size), sizeof(size));
  os.write(payload.data(), static_cast<std::streamsize>(payload.size()));
  const std::uint64_t sum = fnv1a(payload);
  os.write(reinterpret_cast<const char*>(&sum), sizeof(sum));
  out.commit();
}

RunState read_checkpoint(const std::filesystem::path& file) {
  const std::string name = file.string();
  std::ifstream in(file, std::ios::binary);
  if (!in) throw InputError(name + ": cannot open checkpoint (no such file or not readable)");
  std::ostringstream content;
  content << in.rdbuf();
  const std::string bytes = std::move(content).str();
  constexpr std::size_t kHead = sizeof(kMagic) + sizeof(std::uint32_t) + sizeof(std::uint64_t);
  if (bytes.size() < kHead || std::memcmp(bytes.data(), kMagic, sizeof(kMagic)) != 0) {
    throw InputError(name + ": not a Plateau checkpoint (bad magic number)");
  }
  std::uint32_t version = 0;
  std::memcpy(&version, bytes.data() + sizeof(kMagic), sizeof(version));
  if (version != kVersion) {
    throw InputError(name + ": checkpoint format version " + std::to_string(version) +
                     "; this build reads version " + std::to_string(kVersion));
  }
  std::uint64_t size = 0;
  std::memcpy(&size, bytes.data() + sizeof(kMagic) + sizeof(version), sizeof(size));
  if (bytes.size() < kHead || size != bytes.size() - kHead - sizeof(std::uint64_t) ||
      bytes.size() < kHead + 8) {
    throw InputError(name +
                     ": corrupt checkpoint: truncated or padded (size does not match its header)");
  }
  const std::string_view payload(bytes.data() + kHead, size);
  std::uint64_t sum = 0;
  std::memcpy(&sum, bytes.data() + kHead + size, sizeof(sum));
  if (sum != fnv1a(payload)) throw InputError(name + ": corrupt checkpoint: checksum mismatch");

  Reader r(payload, name);
  RunState s;
  s.step = r.get<std::int64_t>();
  s.time = r.get<double>();
  s.substeps_total = r.get<std::int64_t>();
  s.next_frame = r.get<std::int64_t>();
  s.scene_json = r.get_string();
  const std::uint64_t nt = r.get_count(sizeof(Label));
  for (std::uint64_t i = 0; i < nt; ++i) s.tracked_regions.push_back(r.get<Label>());
  s.tracker = get_tracker_settings(r);
  s.tracker_totals = get_report(r);
  const std::uint64_t nr = r.get_count(8);
  for (std::uint64_t i = 0; i < nr; ++i) {
    VolumeRamp v;
    v.region = r.get<Label>();
    v.from = r.get<double>();
    v.to = r.get<double>();
    v.start_step = r.get<std::int64_t>();
    v.over_steps = r.get<std::int64_t>();
    s.ramps.push_back(v);
  }
  FoamMesh& mesh = s.mesh;
  const std::uint64_t nv = r.get_count(49);
  for (std::uint64_t v = 0; v < nv; ++v) {
    const Vec3 x = r.get_vec();
    const Vec3 u = r.get_vec();
    const bool c = r.get<std::uint8_t>() != 0;
    mesh.add_vertex(x, u, c);
  }
  const std::uint64_t na = r.get_count(8);
  for (std::uint64_t a = 0; a < na; ++a) {
    const std::string attr = r.get_string();
    std::vector<double>& values = mesh.vertex_attribute(attr);
    for (std::uint64_t v = 0; v < nv; ++v) values[v] = r.get<double>();
  }
  const std::uint64_t nf = r.get_count(20);
  for (std::uint64_t f = 0; f < nf; ++f) {
    Tri t;
    for (Index& i : t) {
      i = r.get<Index>();
      if (i < 0 || static_cast<std::uint64_t>(i) >= nv)
        r.corrupt("face " + std::to_string(f) + " has a vertex out of range");
    }
    FaceLabels l;
    l.front = r.get<Label>();
    l.back = r.get<Label>();
    if (l.front < 0 || l.back < 0) r.corrupt("face " + std::to_string(f) + " has a negative label");
    try {
      mesh.add_face(t, l);
    } catch (const TopologyError& e) {
      r.corrupt(e.what());
    }
  }
  const std::uint64_t nreg = r.get_count(9);
  RegionTable& regions = mesh.regions();
  for (std::uint64_t l = 0; l < nreg; ++l) {
    const auto kind = r.get<std::uint8_t>();
    const double target = r.get<double>();
    if (kind > static_cast<std::uint8_t>(RegionKind::Dead)) r.corrupt("unknown region kind");
    regions.ensure(static_cast<Label>(l));
    regions[static_cast<Label>(l)].kind = static_cast<RegionKind>(kind);
    regions[static_cast<Label>(l)].target_volume = target;
  }
  if (!r.at_end()) r.corrupt("unexpected data after the region table");
  return s;
}

}  // namespace plateau
