#include "shakelab/sim/scene.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <map>
#include <numeric>
#include <random>
#include <sstream>
#include <toml++/toml.h>

#include "shakelab/sim/observables.hpp"
#include "shakelab/vision/error.hpp"

namespace shakelab::sim {
namespace {

enum class T { kDouble, kInt, kBool, kString };
struct Key {
  const char* name;
  T type;
  const char* def;  // default in TOML syntax
};

// Every key a scene may contain, with its default (docs/simulation.md lists them).
const std::vector<Key>& schema() {
  static const std::vector<Key> k = {
      {"seed", T::kInt, "1"},
      {"gravity_m_s2", T::kDouble, "9.81"},
      {"particles.diameter_m", T::kDouble, "1e-3"},
      {"particles.glass_density_kg_m3", T::kDouble, "2500.0"},
      {"particles.mass_ratio", T::kDouble, "3.06"},
      {"box.length_d", T::kDouble, "100.0"},
      {"box.depth_d", T::kDouble, "5.5"},
      {"box.height_d", T::kDouble, "80.0"},
      {"box.periodic_y", T::kBool, "false"},
      {"drive.gamma", T::kDouble, "9.0"},
      {"drive.amplitude_d", T::kDouble, "3.0"},
      {"drive.match", T::kString, "\"amplitude\""},
      {"drive.shape", T::kString, "\"biparabola\""},
      {"collisions.tc_s", T::kDouble, "1e-5"},
      {"collisions.glass_glass.e_n", T::kDouble, "0.95"},
      {"collisions.glass_glass.e_t", T::kDouble, "0.95"},
      {"collisions.glass_glass.mu", T::kDouble, "0.1"},
      {"collisions.steel_steel.e_n", T::kDouble, "0.85"},
      {"collisions.steel_steel.e_t", T::kDouble, "0.85"},
      {"collisions.steel_steel.mu", T::kDouble, "0.1"},
      {"collisions.steel_glass.e_n", T::kDouble, "0.9"},
      {"collisions.steel_glass.e_t", T::kDouble, "0.9"},
      {"collisions.steel_glass.mu", T::kDouble, "0.1"},
      {"collisions.wall.e_n", T::kDouble, "0.95"},
      {"collisions.wall.e_t", T::kDouble, "0.95"},
      {"collisions.wall.mu", T::kDouble, "0.1"},
      // Default: collisions.wall's value (parse_scene copies it when the key is not given).
      {"collisions.front_back.e_n", T::kDouble, "0.95"},
      {"collisions.front_back.e_t", T::kDouble, "0.95"},
      {"collisions.front_back.mu", T::kDouble, "0.1"},
      {"fill.glass_layers", T::kDouble, "1.5"},
      {"fill.steel_layers", T::kDouble, "1.5"},
      {"fill.packing_fraction", T::kDouble, "0.6"},
      {"fill.initial", T::kString, "\"mixed\""},
      {"fill.settle_s", T::kDouble, "0.1"},
      {"fill.initial_speed_m_s", T::kDouble, "0.05"},
      {"run.periods", T::kInt, "100"},
      {"run.protocol", T::kString, "\"fixed\""},
      {"run.sweep_to_gamma", T::kDouble, "0.0"},
      {"run.sweep_rate_hz_s", T::kDouble, "0.0"},
      {"run.sweep_return", T::kBool, "true"},
      {"output.sample_hz", T::kDouble, "0.0"},
      {"output.frames_fps", T::kDouble, "0.0"},
      {"output.checkpoint_every_periods", T::kInt, "100"},
      {"output.field_cell_d", T::kDouble, "2.0"},
  };
  return k;
}

const Key* find_key(const std::string& name) {
  for (const auto& k : schema())
    if (name == k.name) return &k;
  return nullptr;
}

std::size_t edit_distance(const std::string& a, const std::string& b) {
  std::vector<std::size_t> row(b.size() + 1);
  for (std::size_t j = 0; j <= b.size(); ++j) row[j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i) {
    std::size_t diag = row[0];
    row[0] = i;
    for (std::size_t j = 1; j <= b.size(); ++j) {
      const std::size_t up = row[j];
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diag + (a[i - 1] == b[j - 1] ? 0 : 1)});
      diag = up;
    }
  }
  return row[b.size()];
}

std::string suggestion(const std::string& name) {
  std::string best;
  std::size_t bd = 4;
  for (const auto& k : schema()) {
    const std::size_t d = edit_distance(name, k.name);
    if (d < bd) {
      bd = d;
      best = k.name;
    }
  }
  return best.empty() ? "" : " (did you mean '" + best + "'?)";
}

std::string render(const toml::node& n) {
  std::ostringstream s;
  s.precision(12);  // enough to tell scenes apart in scene_difference
  if (auto v = n.as_string()) s << '"' << v->get() << '"';
  else if (auto i = n.as_integer()) s << i->get();
  else if (auto f = n.as_floating_point()) s << f->get();
  else if (auto b = n.as_boolean()) s << (b->get() ? "true" : "false");
  else s << "(a table or array)";
  return s.str();
}

void check_type(const toml::node& n, const Key& k, const std::string& where) {
  const bool ok = (k.type == T::kDouble && (n.is_floating_point() || n.is_integer())) ||
                  (k.type == T::kInt && n.is_integer()) || (k.type == T::kBool && n.is_boolean()) ||
                  (k.type == T::kString && n.is_string());
  if (!ok) {
    const char* want = k.type == T::kDouble ? "a number" : k.type == T::kInt ? "an integer"
                       : k.type == T::kBool ? "true or false" : "a string";
    throw Error(where + ": key '" + k.name + "' = " + render(n) + ": expected " + want);
  }
}

// Puts value at dotted path in tbl, creating sub-tables.
void set_path(toml::table& tbl, const std::string& path, const toml::node& value) {
  toml::table* t = &tbl;
  std::size_t start = 0;
  for (;;) {
    const std::size_t dot = path.find('.', start);
    const std::string part = path.substr(start, dot == std::string::npos ? std::string::npos : dot - start);
    if (dot == std::string::npos) {
      t->insert_or_assign(part, value);
      return;
    }
    auto it = t->find(part);
    if (it == t->end() || !it->second.is_table()) t->insert_or_assign(part, toml::table{});
    t = t->get(part)->as_table();
    start = dot + 1;
  }
}

// Collects leaf keys of a table as dotted paths.
void leaves(const toml::table& tbl, const std::string& prefix,
            std::vector<std::pair<std::string, const toml::node*>>& out) {
  for (auto&& [k, v] : tbl) {
    const std::string name = prefix.empty() ? std::string(k.str()) : prefix + "." + std::string(k.str());
    if (auto sub = v.as_table()) {
      if (!find_key(name)) leaves(*sub, name, out);
      else out.emplace_back(name, &v);
    } else {
      out.emplace_back(name, &v);
    }
  }
}

// A number key may be written as an integer (check_type allows it). toml++ converts
// an integer to double only when the conversion is exact, so a long integer such as
// 177777777777777777 gave no value (fuzz_scene, 2026-12-15): convert it here; the
// range checks then judge the value.
double get_d(const toml::table& t, const char* key) {
  const toml::node_view<const toml::node> n = t.at_path(key);
  if (auto i = n.as_integer()) return static_cast<double>(i->get());
  return n.value<double>().value();
}
std::int64_t get_i(const toml::table& t, const char* key) { return t.at_path(key).value<std::int64_t>().value(); }
bool get_b(const toml::table& t, const char* key) { return t.at_path(key).value<bool>().value(); }
std::string get_s(const toml::table& t, const char* key) { return t.at_path(key).value<std::string>().value(); }

std::string fmt(double v) {
  std::ostringstream s;
  s.precision(10);
  s << v;
  return s.str();
}

void require(bool ok, const std::string& where, const std::string& key, double value, const std::string& rule) {
  if (!ok) throw Error(where + ": key '" + key + "' = " + fmt(value) + ": " + rule);
}

double layer_count(double layers, double phi, double L_d, double D_d) {
  return layers * phi * L_d * D_d * 6.0 / kPi;
}

}  // namespace

double Scene::shake_hz() const {
  if (gamma <= 0) return 0.0;
  return std::sqrt(gamma * gravity_m_s2 / (4.0 * kPi * kPi * amplitude_m()));
}

std::string Scene::drive_label() const {
  if (drive_shape == DriveShape::kSine) return "sine";
  return std::string("biparabola/") + (drive_match == DriveMatch::kAcceleration ? "acceleration"
                                       : drive_match == DriveMatch::kVelocity   ? "velocity"
                                                                                : "amplitude");
}

int Scene::n_glass() const {
  return static_cast<int>(std::lround(layer_count(glass_layers, packing_fraction, length_d, depth_d)));
}
int Scene::n_steel() const {
  return static_cast<int>(std::lround(layer_count(steel_layers, packing_fraction, length_d, depth_d)));
}

SystemConfig Scene::system() const {
  SystemConfig c;
  c.diameter_m = diameter_m;
  c.length_m = length_d * diameter_m;
  c.depth_m = depth_d * diameter_m;
  c.height_m = height_d * diameter_m;
  c.periodic = {false, periodic_y, false};
  c.gravity_m_s2 = gravity_m_s2;
  const double m_g = glass_density_kg_m3 * kPi * diameter_m * diameter_m * diameter_m / 6.0;
  c.mass_kg = {m_g, mass_ratio * m_g};
  auto law = [](const PairParams& p) { return ContactLaw{p.e_n, p.e_t, p.mu}; };
  c.pair_law = {law(glass_glass), law(steel_steel), law(steel_glass)};
  c.wall_law = law(wall);
  c.front_back_law = law(front_back);
  c.tc_s = tc_s;
  c.drive.amplitude_m = amplitude_m();
  c.drive.shake_hz = shake_hz();
  c.drive.shape = drive_shape;
  c.drive.match = drive_match;
  c.drive.gravity_m_s2 = gravity_m_s2;
  if (sweep) {
    c.drive.sweep_rate_hz_per_s = sweep_rate_hz_s;
    c.drive.sweep_end_hz = std::sqrt(sweep_to_gamma * gravity_m_s2 / (4.0 * kPi * kPi * amplitude_m()));
    c.drive.sweep_return = sweep_return;
  }
  return c;
}

Scene parse_scene(const std::string& toml_text, const std::string& source,
                  const std::vector<std::string>& overrides, std::string* canonical_toml) {
  const std::string where = "scene '" + source + "'";
  toml::table user;
  try {
    user = toml::parse(toml_text, source);
  } catch (const toml::parse_error& e) {
    std::ostringstream s;
    s << where << ": TOML syntax error at line " << e.source().begin.line << ": " << e.description();
    throw Error(s.str());
  }
  toml::table tbl;
  for (const auto& k : schema()) set_path(tbl, k.name, *toml::parse(std::string("v = ") + k.def).get("v"));
  std::vector<std::pair<std::string, const toml::node*>> given;
  leaves(user, "", given);
  std::vector<std::string> explicit_keys;  // given in the file or by --set
  for (const auto& [name, node] : given) {
    const Key* k = find_key(name);
    if (!k) throw Error(where + ": unknown key '" + name + "'" + suggestion(name));
    check_type(*node, *k, where);
    set_path(tbl, name, *node);
    explicit_keys.push_back(name);
  }
  for (const auto& o : overrides) {
    const auto eq = o.find('=');
    if (eq == std::string::npos || eq == 0)
      throw Error("--set '" + o + "': expected KEY=VALUE (e.g. --set drive.gamma=9)");
    std::string name = o.substr(0, eq);
    const std::string value = o.substr(eq + 1);
    if (!find_key(name)) {
      // A bare leaf name is accepted when unique (e.g. gamma -> drive.gamma).
      std::vector<std::string> matches;
      for (const auto& k : schema()) {
        const std::string full = k.name;
        const auto dot = full.rfind('.');
        if (full.substr(dot == std::string::npos ? 0 : dot + 1) == name) matches.push_back(full);
      }
      if (matches.size() != 1) throw Error("--set: unknown key '" + name + "'" + suggestion(name));
      name = matches[0];
    }
    toml::table v;
    try {
      v = toml::parse("v = " + value);
    } catch (const toml::parse_error&) {
      v = toml::table{};
      v.insert("v", value);  // a bare word: a string
    }
    check_type(*v.get("v"), *find_key(name), "--set " + o);
    set_path(tbl, name, *v.get("v"));
    explicit_keys.push_back(name);
  }
  // The front/back walls follow collisions.wall unless told otherwise (the study
  // states one law for all walls); the canonical scene then holds the values used.
  for (const char* leaf : {"e_n", "e_t", "mu"}) {
    const std::string fb = std::string("collisions.front_back.") + leaf;
    if (std::find(explicit_keys.begin(), explicit_keys.end(), fb) == explicit_keys.end())
      set_path(tbl, fb, *tbl.at_path(std::string("collisions.wall.") + leaf).node());
  }
  Scene s;
  s.seed = get_i(tbl, "seed");
  s.gravity_m_s2 = get_d(tbl, "gravity_m_s2");
  s.diameter_m = get_d(tbl, "particles.diameter_m");
  s.glass_density_kg_m3 = get_d(tbl, "particles.glass_density_kg_m3");
  s.mass_ratio = get_d(tbl, "particles.mass_ratio");
  s.length_d = get_d(tbl, "box.length_d");
  s.depth_d = get_d(tbl, "box.depth_d");
  s.height_d = get_d(tbl, "box.height_d");
  s.periodic_y = get_b(tbl, "box.periodic_y");
  s.gamma = get_d(tbl, "drive.gamma");
  s.amplitude_d = get_d(tbl, "drive.amplitude_d");
  const std::string match = get_s(tbl, "drive.match");
  if (match != "amplitude" && match != "acceleration" && match != "velocity")
    throw Error(where + ": key 'drive.match' = \"" + match +
                "\": expected \"amplitude\", \"acceleration\" or \"velocity\"");
  s.drive_match = match == "acceleration" ? DriveMatch::kAcceleration
                  : match == "velocity"   ? DriveMatch::kVelocity
                                          : DriveMatch::kAmplitude;
  s.match_acceleration = s.drive_match == DriveMatch::kAcceleration;
  const std::string shape = get_s(tbl, "drive.shape");
  if (shape != "biparabola" && shape != "sine")
    throw Error(where + ": key 'drive.shape' = \"" + shape + "\": expected \"biparabola\" or \"sine\"");
  s.drive_shape = shape == "sine" ? DriveShape::kSine : DriveShape::kBiparabola;
  if (s.drive_shape == DriveShape::kSine && s.drive_match != DriveMatch::kAmplitude)
    throw Error(where + ": key 'drive.match' = \"" + match +
                "\": the sine drive is the reference itself; drive.match applies to drive.shape = \"biparabola\" only");
  s.tc_s = get_d(tbl, "collisions.tc_s");
  auto pair = [&](const std::string& name, PairParams& p) {
    const std::string base = "collisions." + name + ".";
    p.e_n = get_d(tbl, (base + "e_n").c_str());
    p.e_t = get_d(tbl, (base + "e_t").c_str());
    p.mu = get_d(tbl, (base + "mu").c_str());
    require(p.e_n > 0 && p.e_n <= 1, where, base + "e_n", p.e_n, "restitution must be in (0, 1]");
    // e_t is Walton's tangential restitution beta0: -1 smooth ... +1 perfectly rough.
    require(p.e_t >= -1 && p.e_t <= 1, where, base + "e_t", p.e_t,
            "tangential restitution (Walton's beta0) must be in [-1, 1] (-1 smooth, +1 perfectly rough)");
    require(p.mu >= 0, where, base + "mu", p.mu, "friction coefficient must be >= 0");
  };
  pair("glass_glass", s.glass_glass);
  pair("steel_steel", s.steel_steel);
  pair("steel_glass", s.steel_glass);
  pair("wall", s.wall);
  pair("front_back", s.front_back);
  s.glass_layers = get_d(tbl, "fill.glass_layers");
  s.steel_layers = get_d(tbl, "fill.steel_layers");
  s.packing_fraction = get_d(tbl, "fill.packing_fraction");
  const std::string init = get_s(tbl, "fill.initial");
  if (init == "mixed") s.initial = InitialState::kMixed;
  else if (init == "steel_on_top") s.initial = InitialState::kSteelOnTop;
  else if (init == "glass_on_top") s.initial = InitialState::kGlassOnTop;
  else if (init == "side_by_side") s.initial = InitialState::kSideBySide;
  else
    throw Error(where + ": key 'fill.initial' = \"" + init +
                "\": expected \"mixed\", \"steel_on_top\", \"glass_on_top\" or \"side_by_side\"");
  s.settle_s = get_d(tbl, "fill.settle_s");
  s.initial_speed_m_s = get_d(tbl, "fill.initial_speed_m_s");
  s.periods = get_i(tbl, "run.periods");
  const std::string protocol = get_s(tbl, "run.protocol");
  if (protocol != "fixed" && protocol != "sweep")
    throw Error(where + ": key 'run.protocol' = \"" + protocol + "\": expected \"fixed\" or \"sweep\"");
  s.sweep = protocol == "sweep";
  s.sweep_to_gamma = get_d(tbl, "run.sweep_to_gamma");
  s.sweep_rate_hz_s = get_d(tbl, "run.sweep_rate_hz_s");
  s.sweep_return = get_b(tbl, "run.sweep_return");
  s.sample_hz = get_d(tbl, "output.sample_hz");
  s.frames_fps = get_d(tbl, "output.frames_fps");
  s.checkpoint_every_periods = get_i(tbl, "output.checkpoint_every_periods");
  s.field_cell_d = get_d(tbl, "output.field_cell_d");

  // Every number must be finite (issue 15: inf in any key hung the run or gave NaN
  // series in a file marked complete); then the rules of each key.
  for (const Key& k : schema())
    if (k.type == T::kDouble) {
      const double v = get_d(tbl, std::string(k.name).c_str());
      require(std::isfinite(v), where, std::string(k.name), v, "must be a finite number");
      require(std::fabs(v) <= 1e12, where, std::string(k.name), v, "is out of range (no scene quantity exceeds 1e12 in its unit)");
    }
  // Bounds that protect the machine: the event core keeps every sphere in memory
  // (about 1 kB each with cell lists and events) and a run of 2 million spheres
  // already takes days; counts are computed in double so that they cannot overflow.
  {
    constexpr double kMaxSpheres = 2e6;
    const double n_d = layer_count(s.glass_layers, s.packing_fraction, s.length_d, s.depth_d) +
                       layer_count(s.steel_layers, s.packing_fraction, s.length_d, s.depth_d);
    if (n_d > kMaxSpheres)
      throw Error(where + ": the fill asks for " + fmt(n_d) +
                  " spheres (fill.glass_layers, fill.steel_layers, box.length_d, box.depth_d); at most 2e6 are "
                  "allowed (every sphere is held in memory and such a run takes days)");
    require(s.periods <= 100000000, where, "run.periods", static_cast<double>(s.periods),
            "must be <= 1e8 (longer runs are sequences of --resume)");
    require(s.frames_fps <= 1e7, where, "output.frames_fps", s.frames_fps,
            "must be <= 1e7 frames/s (above any camera; each frame stores every sphere)");
    require(s.sample_hz <= 1e7, where, "output.sample_hz", s.sample_hz, "must be <= 1e7 samples/s");
  }
  // Rules beyond types.
  require(s.gravity_m_s2 >= 0, where, "gravity_m_s2", s.gravity_m_s2, "must be >= 0");
  require(s.diameter_m > 0, where, "particles.diameter_m", s.diameter_m, "must be > 0");
  require(s.glass_density_kg_m3 > 0, where, "particles.glass_density_kg_m3", s.glass_density_kg_m3, "must be > 0");
  require(s.mass_ratio > 0, where, "particles.mass_ratio", s.mass_ratio, "must be > 0");
  require(s.length_d >= 3, where, "box.length_d", s.length_d, "must be at least 3 diameters");
  require(s.depth_d >= (s.periodic_y ? 3.0001 : 1.0), where, "box.depth_d", s.depth_d,
          s.periodic_y ? "a periodic depth must be at least 3 diameters" : "must be at least 1 diameter");
  require(s.height_d >= 3, where, "box.height_d", s.height_d, "must be at least 3 diameters");
  require(s.gamma > 0, where, "drive.gamma", s.gamma, "must be > 0 (Gamma = 4 pi^2 A f^2 / g)");
  require(s.amplitude_d > 0, where, "drive.amplitude_d", s.amplitude_d, "must be > 0");
  require(s.tc_s >= 0, where, "collisions.tc_s", s.tc_s, "must be >= 0");
  require(s.glass_layers >= 0, where, "fill.glass_layers", s.glass_layers, "must be >= 0");
  require(s.steel_layers >= 0, where, "fill.steel_layers", s.steel_layers, "must be >= 0");
  require(s.glass_layers + s.steel_layers > 0, where, "fill.glass_layers", s.glass_layers,
          "the fill is empty (fill.glass_layers + fill.steel_layers must be > 0)");
  require(s.packing_fraction > 0 && s.packing_fraction <= 0.74, where, "fill.packing_fraction",
          s.packing_fraction, "must be in (0, 0.74]");
  require(s.settle_s >= 0, where, "fill.settle_s", s.settle_s, "must be >= 0");
  require(s.initial_speed_m_s >= 0, where, "fill.initial_speed_m_s", s.initial_speed_m_s, "must be >= 0");
  require(s.periods >= 0, where, "run.periods", static_cast<double>(s.periods), "must be >= 0");
  require(s.sample_hz >= 0, where, "output.sample_hz", s.sample_hz, "must be >= 0");
  require(s.frames_fps >= 0, where, "output.frames_fps", s.frames_fps, "must be >= 0");
  require(s.checkpoint_every_periods >= 0, where, "output.checkpoint_every_periods",
          static_cast<double>(s.checkpoint_every_periods), "must be >= 0");
  require(s.field_cell_d > 0, where, "output.field_cell_d", s.field_cell_d, "must be > 0");
  if (s.sweep) {
    require(s.sweep_to_gamma > s.gamma, where, "run.sweep_to_gamma", s.sweep_to_gamma,
            "a sweep must end above drive.gamma = " + fmt(s.gamma));
    require(s.sweep_rate_hz_s > 0, where, "run.sweep_rate_hz_s", s.sweep_rate_hz_s, "must be > 0 for a sweep");
  }
  // The fill must fit: the loose starting lattice (spacing 1.05 d) and the rest
  // height F d, both under the lid with room for the drive's stroke.
  const int per_layer = static_cast<int>(std::floor((s.length_d - 1) / 1.05) + 1) *
                        static_cast<int>(std::floor((s.depth_d - 1) / 1.05) + 1);
  const int n = s.n_glass() + s.n_steel();
  const int lattice_layers = (n + per_layer - 1) / per_layer;
  const double lattice_top_d = 1.0 + 1.05 * lattice_layers;
  const double need_d = std::max(lattice_top_d, s.glass_layers + s.steel_layers) + 2 * s.amplitude_d;
  if (need_d > s.height_d)
    throw Error(where + ": the fill overflows the box: fill.glass_layers + fill.steel_layers = " +
                fmt(s.glass_layers + s.steel_layers) + " layers (" + std::to_string(n) +
                " spheres, a starting lattice " + fmt(lattice_top_d) + " d high, plus 2 drive.amplitude_d) need " +
                fmt(need_d) + " d but box.height_d = " + fmt(s.height_d));
  (void)find_key;
  if (canonical_toml) {
    std::ostringstream out;
    out << tbl;
    *canonical_toml = out.str();
  }
  return s;
}

Scene load_scene(const std::string& path, const std::vector<std::string>& overrides,
                 std::string* canonical_toml) {
  std::ifstream f(path);
  if (!f) throw Error("cannot read scene '" + path + "'");
  std::stringstream ss;
  ss << f.rdbuf();
  return parse_scene(ss.str(), path, overrides, canonical_toml);
}

std::string scene_difference(const std::string& a, const std::string& b) {
  // Found by fuzz_checkpoint (issue 15): a damaged scene stored in a checkpoint
  // threw toml::parse_error past Runner::resume.
  const auto parse = [](const std::string& text, const char* which) {
    try {
      return toml::parse(text);
    } catch (const toml::parse_error& e) {
      throw Error(std::string(which) + " scene is not valid TOML (" + std::string(e.description()) + ")");
    }
  };
  const toml::table ta = parse(a, "the first"), tb = parse(b, "the second");
  for (const auto& k : schema()) {
    const std::string name = k.name;
    if (name == "run.periods" || name.rfind("output.", 0) == 0) continue;
    // A scene stored before collisions.front_back existed used collisions.wall there.
    const auto at = [&name](const toml::table& t) {
      auto n = t.at_path(name);
      if (!n.node() && name.rfind("collisions.front_back.", 0) == 0)
        n = t.at_path("collisions.wall." + name.substr(std::string("collisions.front_back.").size()));
      return n;
    };
    const auto na = at(ta), nb = at(tb);
    const std::string ra = na.node() ? render(*na.node()) : "(absent)";
    const std::string rb = nb.node() ? render(*nb.node()) : "(absent)";
    if (ra != rb) return name + ": " + ra + " vs " + rb;
  }
  return "";
}

FillResult fill_and_settle(const Scene& scene, const std::function<bool()>& stop) {
  SystemConfig cfg = scene.system();
  cfg.drive = DriveConfig{};  // static box while settling
  const double d = scene.diameter_m, s = 1.05 * d;
  const int nx = static_cast<int>(std::floor((scene.length_d - 1) / 1.05) + 1);
  const int ny = static_cast<int>(std::floor((scene.depth_d - 1) / 1.05) + 1);
  const int ng = scene.n_glass(), ns = scene.n_steel(), n = ng + ns;
  std::mt19937_64 rng(static_cast<std::uint64_t>(scene.seed));
  // Sites bottom-up, each layer in random order (a partial top layer is spread out).
  std::vector<Vec3> sites;
  const double x0 = 0.5 * (cfg.length_m - (nx - 1) * s), y0 = 0.5 * (cfg.depth_m - (ny - 1) * s);
  for (int layer = 0; static_cast<int>(sites.size()) < n; ++layer) {
    std::vector<Vec3> l;
    for (int iy = 0; iy < ny; ++iy)
      for (int ix = 0; ix < nx; ++ix) l.push_back({x0 + ix * s, y0 + iy * s, 0.5 * d + 0.01 * d + layer * s});
    std::shuffle(l.begin(), l.end(), rng);
    sites.insert(sites.end(), l.begin(), l.end());
  }
  sites.resize(static_cast<std::size_t>(n));
  std::vector<int> species(static_cast<std::size_t>(n));
  for (int i = 0; i < n; ++i) {
    const bool steel_first = scene.initial == InitialState::kGlassOnTop;
    species[static_cast<std::size_t>(i)] = steel_first ? (i < ns ? 1 : 0) : (i < ng ? 0 : 1);
  }
  if (scene.initial == InitialState::kMixed) std::shuffle(species.begin(), species.end(), rng);
  if (scene.initial == InitialState::kSideBySide) {
    // The ng sites nearest the left wall take the glass (all heights of those columns), so
    // each species stands on its own share of the base at about the same rest height.
    std::vector<std::size_t> by_x(static_cast<std::size_t>(n));
    std::iota(by_x.begin(), by_x.end(), std::size_t{0});
    std::stable_sort(by_x.begin(), by_x.end(), [&sites](std::size_t a, std::size_t b) { return sites[a].x < sites[b].x; });
    for (std::size_t k = 0; k < by_x.size(); ++k) species[by_x[k]] = static_cast<int>(k) < ng ? 0 : 1;
  }
  std::normal_distribution<double> gauss(0.0, scene.initial_speed_m_s / std::sqrt(3.0));
  Simulation sim(cfg);
  for (int i = 0; i < n; ++i) {
    const Vec3 v{gauss(rng), gauss(rng), gauss(rng)};
    sim.add_particle(sites[static_cast<std::size_t>(i)], v, {}, species[static_cast<std::size_t>(i)]);
  }
  sim.start(0.0);
  if (scene.settle_s > 0)
    while (!sim.run_until(scene.settle_s, 20000))
      if (stop && stop()) throw Interrupted();
  FillResult out;
  const double t = sim.time();
  double zsum = 0;
  for (int i = 0; i < n; ++i) {
    Particle p = sim.particle(i);
    p.r = sim.position(i, t);
    p.v = sim.velocity(i, t);
    p.t = 0.0;
    p.t_coll = -kInf;
    p.count = 0;
    zsum += p.r.z;
    out.particles.push_back(p);
  }
  out.rest_height_m = n > 0 ? 2.0 * zsum / n : 0.0;
  out.rest_packing_fraction =
      n > 0 ? n * (kPi * d * d * d / 6.0) / (cfg.length_m * cfg.depth_m * out.rest_height_m) : 0.0;
  out.settle_events = sim.stats().events;
  return out;
}

}  // namespace shakelab::sim
