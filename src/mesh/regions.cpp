#include "plateau/regions.hpp"

#include "plateau/error.hpp"

namespace plateau {

void RegionTable::ensure(Label label) {
  PLATEAU_ASSERT(label >= 0, "negative region label");
  while (size() <= label) {
    Region r;
    r.kind = regions_.empty() ? RegionKind::Open : RegionKind::Closed;
    regions_.push_back(r);
  }
}

void RegionTable::set_open(Label l) {
  ensure(l);
  (*this)[l].kind = RegionKind::Open;
  (*this)[l].target_volume = std::nan("");
}

void RegionTable::set_closed(Label l, double target_volume) {
  ensure(l);
  (*this)[l].kind = RegionKind::Closed;
  (*this)[l].target_volume = target_volume;
}

void RegionTable::set_dead(Label l) {
  ensure(l);
  (*this)[l].kind = RegionKind::Dead;
}

std::vector<Label> RegionTable::closed() const {
  std::vector<Label> out;
  for (Label l = 0; l < size(); ++l) {
    if (is_closed(l)) out.push_back(l);
  }
  return out;
}

std::vector<Label> RegionTable::open() const {
  std::vector<Label> out;
  for (Label l = 0; l < size(); ++l) {
    if (is_open(l)) out.push_back(l);
  }
  return out;
}

Label RegionTable::add_closed(double target_volume) {
  const Label l = size();
  ensure(l);
  set_closed(l, target_volume);
  return l;
}

}  // namespace plateau
