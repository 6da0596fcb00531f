// The region table: what each label means. A region is open (outside air, the sides of a film on a
// wire: volume not conserved), closed (a bubble: volume conserved, with a target) or dead (burst).
#pragma once

#include <cmath>
#include <vector>

#include "plateau/types.hpp"

namespace plateau {

enum class RegionKind : std::uint8_t { Open, Closed, Dead };

struct Region {
  RegionKind kind = RegionKind::Open;
  /// Target volume of a closed region; NaN until set (scene setup sets it to the measured volume).
  double target_volume = std::nan("");
};

class RegionTable {
 public:
  /// Number of labels the table knows (labels 0 .. size()-1).
  [[nodiscard]] Label size() const { return static_cast<Label>(regions_.size()); }
  /// Grows the table so that `label` exists; new entries are closed with an unset target
  /// (except label 0, which is open).
  void ensure(Label label);
  [[nodiscard]] bool contains(Label l) const { return l >= 0 && l < size(); }
  [[nodiscard]] const Region& operator[](Label l) const { return regions_[static_cast<std::size_t>(l)]; }
  Region& operator[](Label l) { return regions_[static_cast<std::size_t>(l)]; }
  [[nodiscard]] bool is_open(Label l) const { return (*this)[l].kind == RegionKind::Open; }
  [[nodiscard]] bool is_closed(Label l) const { return (*this)[l].kind == RegionKind::Closed; }
  [[nodiscard]] bool is_dead(Label l) const { return (*this)[l].kind == RegionKind::Dead; }
  void set_open(Label l);
  void set_closed(Label l, double target_volume);
  void set_dead(Label l);
  /// Labels of the closed regions, ascending.
  [[nodiscard]] std::vector<Label> closed() const;
  /// Labels of the open regions, ascending.
  [[nodiscard]] std::vector<Label> open() const;
  /// Appends a new closed region and returns its label.
  Label add_closed(double target_volume);

 private:
  std::vector<Region> regions_;
};

}  // namespace plateau
