// Mesh measurements, the stats.csv table and the frame comments that carry a run's region table.
#include "plateau/stats.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <fstream>
#include <limits>
#include <sstream>

#include "plateau/edges.hpp"
#include "plateau/error.hpp"
#include "plateau/flow.hpp"
#include "plateau/geometry.hpp"
#include "plateau/intersect.hpp"
#include "plateau/io.hpp"
#include "plateau/mesh.hpp"
#include "plateau/scene.hpp"

namespace plateau {

namespace {

bool parse_double(std::string_view s, double& out) {
  if (s == "nan") {
    out = std::nan("");
    return true;
  }
  if (s == "inf" || s == "-inf") {
    out = s[0] == '-' ? -std::numeric_limits<double>::infinity()
                      : std::numeric_limits<double>::infinity();
    return true;
  }
  const auto r = std::from_chars(s.data(), s.data() + s.size(), out);
  return r.ec == std::errc() && r.ptr == s.data() + s.size();
}

template <class Int>
bool parse_int(std::string_view s, Int& out) {
  const auto r = std::from_chars(s.data(), s.data() + s.size(), out);
  return !s.empty() && r.ec == std::errc() && r.ptr == s.data() + s.size();
}

std::vector<std::string_view> split_words(std::string_view s) {
  std::vector<std::string_view> out;
  std::size_t i = 0;
  while (i < s.size()) {
    while (i < s.size() && (s[i] == ' ' || s[i] == '\t')) ++i;
    const std::size_t start = i;
    while (i < s.size() && s[i] != ' ' && s[i] != '\t') ++i;
    if (i > start) out.push_back(s.substr(start, i - start));
  }
  return out;
}

}  // namespace

std::string format_double(double x) {
  if (std::isnan(x)) return "nan";
  if (std::isinf(x)) return x > 0 ? "inf" : "-inf";
  char buf[64];
  const auto r = std::to_chars(buf, buf + sizeof(buf), x);
  return std::string(buf, r.ptr);
}

MeshMeasure measure_mesh(const FoamMesh& mesh) {
  MeshMeasure m;
  m.vertices = mesh.num_vertices();
  m.faces = mesh.num_faces();
  m.total_area = total_area(mesh);
  const std::vector<double> vols = region_volumes(mesh);
  for (Label r : mesh.regions().closed()) {
    if (r >= static_cast<Label>(vols.size())) continue;
    const double v = vols[static_cast<std::size_t>(r)];
    m.volumes[r] = v;
    const double t = mesh.regions()[r].target_volume;
    if (std::isfinite(t) && t != 0) {
      m.targets[r] = t;
      m.drift[r] = (v - t) / t;
    }
  }
  m.max_volume_drift = max_volume_drift(mesh);
  const EdgeList edges = build_edges(mesh);
  m.junctions = count_junctions(mesh, edges);
  const PlateauAngles a = measure_plateau_angles(mesh, edges, true);
  m.triple_angle_rms_deg = a.triple_rms_deg;
  m.triple_angle_max_deg = a.triple_max_deg;
  m.quad_angle_rms_deg = a.quad_rms_deg;
  m.quad_angle_max_deg = a.quad_max_deg;
  m.kinetic_energy = kinetic_energy(mesh, lumped_masses(mesh));
  return m;
}

bool intersection_free(const FoamMesh& mesh) {
  IntersectionOptions opt;
  opt.max_pairs = 1;
  return find_intersecting_pairs(mesh.positions(), mesh.triangles(), mesh.face_alive(), opt)
      .empty();
}

// ---- frame comments ----------------------------------------------------------------------------

std::vector<std::string> frame_comments(const FoamMesh& mesh, const std::string& scene,
                                        std::int64_t step, double time) {
  std::vector<std::string> out;
  if (!scene.empty() && scene.find_first_of("\r\n") == std::string::npos)
    out.push_back("plateau scene " + scene);
  out.push_back("plateau step " + std::to_string(step));
  out.push_back("plateau time " + format_double(time));
  const RegionTable& regions = mesh.regions();
  for (Label l = 0; l < regions.size(); ++l) {
    std::string line = "plateau region " + std::to_string(l) + " ";
    if (regions.is_open(l)) {
      line += "open";
    } else if (regions.is_dead(l)) {
      line += "dead";
    } else {
      line += "closed " + format_double(regions[l].target_volume);
    }
    out.push_back(line);
  }
  return out;
}

FrameInfo apply_frame_comments(const std::vector<std::string>& comments, FoamMesh& mesh,
                               const std::string& origin) {
  FrameInfo info;
  for (const std::string& c : comments) {
    const std::vector<std::string_view> w = split_words(c);
    if (w.size() < 2 || w[0] != "plateau") continue;
    auto bad = [&] { throw InputError(origin + ": malformed comment 'comment " + c + "'"); };
    if (w[1] == "scene") {
      if (w.size() >= 3) info.scene = std::string(w[2]);
    } else if (w[1] == "step") {
      std::int64_t s = 0;
      if (w.size() != 3 || !parse_int(w[2], s)) bad();
      info.step = s;
    } else if (w[1] == "time") {
      double t = 0;
      if (w.size() != 3 || !parse_double(w[2], t)) bad();
      info.time = t;
    } else if (w[1] == "region") {
      Label l = 0;
      if (w.size() < 4 || !parse_int(w[2], l) || l < 0 || l > 1'000'000) bad();
      RegionTable& regions = mesh.regions();
      if (w[3] == "open" && w.size() == 4) {
        regions.set_open(l);
      } else if (w[3] == "dead" && w.size() == 4) {
        regions.set_dead(l);
      } else if (w[3] == "closed" && w.size() == 5) {
        double t = 0;
        if (!parse_double(w[4], t)) bad();
        regions.set_closed(l, t);
      } else {
        bad();
      }
      info.has_regions = true;
    }
  }
  return info;
}

double median(std::vector<double> v) {
  if (v.empty()) return 0;
  const std::size_t mid = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(mid), v.end());
  const double hi = v[mid];
  if (v.size() % 2 == 1) return hi;
  const double lo = *std::max_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(mid));
  return 0.5 * (lo + hi);
}

// ---- stats.csv ---------------------------------------------------------------------------------

std::string StatsCsv::header() const {
  std::string h =
      "step,time,vertices,faces,total_area,max_volume_drift,triple_angle_rms_deg,quad_angle_rms_"
      "deg,"
      "kinetic_energy,step_ms,substeps,max_faces_per_edge,merges,pinches,bursts,t1,triple_junction_edges";
  for (Label l : closed_) h += ",volume_drift_" + std::to_string(l);
  return h;
}

std::string StatsCsv::row(const StatsRow& r) const {
  const MeshMeasure& m = r.measure;
  std::string s = std::to_string(r.step);
  auto add = [&](const std::string& v) {
    s += ',';
    s += v;
  };
  add(format_double(r.time));
  add(std::to_string(m.vertices));
  add(std::to_string(m.faces));
  add(format_double(m.total_area));
  add(format_double(m.max_volume_drift));
  add(format_double(m.triple_angle_rms_deg));
  add(format_double(m.quad_angle_rms_deg));
  add(format_double(m.kinetic_energy));
  add(format_double(r.step_ms));
  add(std::to_string(r.substeps));
  add(std::to_string(m.junctions.max_faces_per_edge));
  add(std::to_string(r.totals.merges));
  add(std::to_string(r.totals.pinches));
  add(std::to_string(r.totals.bursts));
  add(std::to_string(r.totals.t1));
  add(std::to_string(m.junctions.triple_edges));
  for (Label l : closed_) {
    const auto it = m.drift.find(l);
    add(it == m.drift.end() ? std::string("nan") : format_double(it->second));
  }
  return s;
}

std::vector<std::string> read_stats_rows(const std::filesystem::path& file,
                                         const std::string& header, std::int64_t max_step) {
  std::vector<std::string> rows;
  std::ifstream in(file);
  if (!in) return rows;
  std::string line;
  if (!std::getline(in, line) || line != header) return rows;
  while (std::getline(in, line)) {
    if (line.empty()) continue;
    const std::size_t comma = line.find(',');
    std::int64_t step = 0;
    if (!parse_int(std::string_view(line).substr(0, comma), step)) continue;
    if (step <= max_step) rows.push_back(line);
  }
  return rows;
}

// ---- reports -----------------------------------------------------------------------------------

FileMeasure measure_file(const std::filesystem::path& file, const std::filesystem::path& labels) {
  const MeshData data = read_mesh(file, labels);
  FoamMesh mesh = FoamMesh::from_data(data);
  FileMeasure out;
  out.frame = apply_frame_comments(data.comments, mesh, file.string());
  ValidateOptions vo;
  vo.check_volumes = false;
  try {
    mesh.validate(vo);
  } catch (const TopologyError& e) {
    throw InputError(describe_topology_error(data, e));
  }
  out.measure = measure_mesh(mesh);
  out.intersection_free = intersection_free(mesh);
  return out;
}

namespace {

nlohmann::json by_label(const std::map<Label, double>& values) {
  nlohmann::json o = nlohmann::json::object();
  for (const auto& [l, v] : values) o[std::to_string(l)] = v;
  return o;
}

}  // namespace

void add_measure_keys(nlohmann::json& j, const MeshMeasure& m) {
  j["region_volumes"] = by_label(m.volumes);
  j["region_target_volumes"] = by_label(m.targets);
  j["max_volume_drift"] = m.max_volume_drift;
  j["triple_junction_edges"] = m.junctions.triple_edges;
  j["quad_junction_vertices"] = m.junctions.quad_vertices;
  j["max_faces_per_edge"] = m.junctions.max_faces_per_edge;
  j["triple_angle_rms_deg"] = m.triple_angle_rms_deg;
  j["triple_angle_max_deg"] = m.triple_angle_max_deg;
  j["quad_angle_rms_deg"] = m.quad_angle_rms_deg;
  j["quad_angle_max_deg"] = m.quad_angle_max_deg;
  j["kinetic_energy"] = m.kinetic_energy;
}

nlohmann::json file_measure_to_json(const FileMeasure& fm) {
  const MeshMeasure& m = fm.measure;
  nlohmann::json j;
  if (fm.frame.step) j["step"] = *fm.frame.step;
  if (fm.frame.time) j["time"] = *fm.frame.time;
  if (!fm.frame.scene.empty()) j["scene"] = fm.frame.scene;
  j["vertices"] = m.vertices;
  j["faces"] = m.faces;
  j["total_area"] = m.total_area;
  add_measure_keys(j, m);
  j["volume_drift"] = by_label(m.drift);
  j["higher_junction_edges"] = m.junctions.higher_edges;
  j["boundary_edges"] = m.junctions.boundary_edges;
  j["intersection_free"] = fm.intersection_free;
  return j;
}

std::string file_measure_to_text(const FileMeasure& fm) {
  const MeshMeasure& m = fm.measure;
  std::ostringstream os;
  os.precision(10);
  if (fm.frame.step) os << "step              " << *fm.frame.step << "\n";
  if (fm.frame.time) os << "time              " << *fm.frame.time << "\n";
  os << "vertices          " << m.vertices << "\nfaces             " << m.faces << "\n";
  os << "total area        " << m.total_area << "\n";
  for (const auto& [l, v] : m.volumes) {
    os << "region " << l << " volume   " << v;
    const auto t = m.targets.find(l);
    if (t != m.targets.end()) os << "  (target " << t->second << ", drift " << m.drift.at(l) << ")";
    os << "\n";
  }
  if (!m.targets.empty()) os << "max volume drift  " << m.max_volume_drift << "\n";
  os << "junctions         " << m.junctions.triple_edges << " triple edges, "
     << m.junctions.higher_edges << " higher edges, " << m.junctions.quad_vertices
     << " quad vertices, " << m.junctions.boundary_edges << " boundary edges, max "
     << m.junctions.max_faces_per_edge << " faces per edge\n";
  os << "triple angles     rms " << m.triple_angle_rms_deg << " deg, max " << m.triple_angle_max_deg
     << " deg\n";
  os << "quad angles       rms " << m.quad_angle_rms_deg << " deg, max " << m.quad_angle_max_deg
     << " deg\n";
  os << "intersection free " << (fm.intersection_free ? "yes" : "no") << "\n";
  return os.str();
}

}  // namespace plateau
